"""Sub-commands of the ``remnant`` CLI (see :mod:`remnant.cli`)."""
