"""CAN side of the host tools: bus opening (SocketCAN, CAN FD), the protocol codec over the DBC
(``id = base + node``), exact frame bit lengths and bus-time pacing / load accounting.

Modules: :mod:`~remnant.can.dbc` (where the DBC is), :mod:`~remnant.can.codec`,
:mod:`~remnant.can.bitlen`, :mod:`~remnant.can.pacing`, :mod:`~remnant.can.bus`,
:mod:`~remnant.can.client` (request/ack helpers of the operator commands).
"""
