"""Telemetry over LCM: the generated types (:mod:`.types`), the channels (:mod:`.channels`),
the CAN -> LCM bridge (:mod:`.bridge`) and the LCM connection (:mod:`.publisher`)."""
