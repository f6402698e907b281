"""``remnant monitor``: the live dashboard over the telemetry (:mod:`.view` draws a
:class:`remnant.telemetry.mirror.Mirror`, :mod:`.snapshot` turns it into JSON)."""
