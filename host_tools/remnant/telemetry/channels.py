"""The LCM channels the telemetry bridge publishes on, and its default URL.

====================  =====================  ==============================================
channel               type                   when
====================  =====================  ==============================================
REMNANT_CHANNEL       channel_telemetry_t    per channel: each iteration (drive + measurement
                                             frames) and each ChannelStatus
REMNANT_HEALTH        node_health_t          each node Heartbeat (every 100 ms)
REMNANT_EVENT         run_event_t            START / STOP / FAULT / CLEAR
REMNANT_TRUTH         plant_truth_t          the simulated plant's true remnant (simulation)
====================  =====================  ==============================================

The URL's ``ttl=0`` keeps the multicast on this host; it needs a multicast route on the loopback
(``ip route add 224.0.0.0/4 dev lo``) when no other interface carries one.
"""
CHANNEL_TELEMETRY = "REMNANT_CHANNEL"
NODE_HEALTH = "REMNANT_HEALTH"
RUN_EVENT = "REMNANT_EVENT"
PLANT_TRUTH = "REMNANT_TRUTH"
ALL = (CHANNEL_TELEMETRY, NODE_HEALTH, RUN_EVENT, PLANT_TRUTH)

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"
ROUTE_FIX = "ip route add 224.0.0.0/4 dev lo"
