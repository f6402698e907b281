"""``remnant report``: the run from a telemetry log as files (:mod:`.sources` reads lcm-logger
and CAN logs into a Mirror, :mod:`.tables` the per-channel CSV/JSON and the summary,
:mod:`.plots` the PNGs)."""
