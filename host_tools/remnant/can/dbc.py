"""Where the CAN contract (``remnant.dbc``) is found: the one place that knows.

Order: ``$REMNANT_DBC`` (a path, for experiments), ``<repo>/protocol/remnant.dbc`` when this
package is the source tree's ``host_tools/remnant`` (an editable install's package copy is only as
new as the last install), then the copy installed in the package (``remnant/remnant.dbc``, via
importlib.resources: the only one a wheel has).
"""
from __future__ import annotations

import os
from functools import lru_cache
from importlib import resources
from pathlib import Path

from remnant.cli import CliFailure

DBC_NAME = "remnant.dbc"
_PACKAGE = Path(__file__).resolve().parents[1]
# only when this package is the source tree's host_tools/remnant (editable install, PYTHONPATH);
# an installed wheel has no source tree and reads its own copy
SOURCE_TREE_DBC = (_PACKAGE.parents[1] / "protocol" / DBC_NAME
                   if _PACKAGE.parent.name == "host_tools" else None)


class DbcNotFound(CliFailure, FileNotFoundError):
    """No DBC where :func:`dbc_path` looks (a CLI failure: one line, exit 1)."""


def dbc_path() -> Path:
    """Path of the DBC file; raises :class:`DbcNotFound` naming every place looked at."""
    env = os.environ.get("REMNANT_DBC")
    if env:
        p = Path(env)
        if p.is_file():
            return p
        raise DbcNotFound(f"REMNANT_DBC={env} does not exist")
    tried = []
    if SOURCE_TREE_DBC is not None:
        if SOURCE_TREE_DBC.is_file():
            return SOURCE_TREE_DBC
        tried.append(str(SOURCE_TREE_DBC))
    try:
        res = resources.files("remnant").joinpath(DBC_NAME)
        if res.is_file():
            return Path(str(res))
        tried.append(str(res))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - odd installs
        pass
    raise DbcNotFound("remnant.dbc not found (looked at: " + ", ".join(tried) + ")")


@lru_cache(maxsize=4)
def _load(path: str):
    import cantools

    return cantools.database.load_file(path, database_format="dbc", strict=True)


def load_database():
    """The cantools database of the protocol (cached per path)."""
    return _load(str(dbc_path()))
