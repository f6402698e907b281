"""The LCM types of the telemetry (``remnant_lcm``), generated from protocol/schema.toml.

``protocol/gen.py --lcm-dir`` writes the ``.lcm`` files, ``lcm-gen --python`` the Python
classes; both run once per schema into a cache directory keyed by the schema's hash
(``$XDG_CACHE_HOME/remnant/lcm-<hash>``, else ``~/.cache/...``), so a schema edit regenerates
and nothing generated is committed. :func:`lcm_types` returns the imported package.
"""
from __future__ import annotations

import hashlib
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

from remnant.cli import CliFailure

ROOT = Path(__file__).resolve().parents[3]
SCHEMA = ROOT / "protocol" / "schema.toml"
GEN = ROOT / "protocol" / "gen.py"
PACKAGE = "remnant_lcm"


class LcmToolMissing(CliFailure):
    """lcm-gen (or another LCM tool) is not installed."""


def lcm_tool(name: str) -> str:
    """Path of an LCM command-line tool: next to this Python first (a venv not on PATH), then PATH."""
    here = Path(sys.executable).parent / name
    if here.is_file() and os.access(here, os.X_OK):
        return str(here)
    found = shutil.which(name)
    if found is None:
        raise LcmToolMissing(f"{name} not found (install the LCM wheel: pip install lcm)")
    return found


def cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "remnant"


def schema_hash() -> str:
    h = hashlib.sha256(SCHEMA.read_bytes())
    h.update(GEN.read_bytes())  # a generator change regenerates too
    return h.hexdigest()[:16]


def _generate(dest: Path) -> None:
    """Write the .lcm files and the Python package into ``dest`` (a fresh directory)."""
    lcm_gen = lcm_tool("lcm-gen")
    lcm_dir = dest / "lcm"
    py_dir = dest / "python"
    _run([sys.executable, str(GEN), "--lcm-dir", str(lcm_dir)])
    _run([lcm_gen, "--python", "--ppath", str(py_dir),
          *sorted(str(p) for p in (lcm_dir / PACKAGE).glob("*.lcm"))])
    if not (py_dir / PACKAGE / "__init__.py").is_file():
        raise CliFailure(f"lcm-gen wrote no {PACKAGE} package into {py_dir}")


def _run(argv: list[str]) -> None:
    r = subprocess.run(argv, capture_output=True, text=True)
    if r.returncode != 0:
        last = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["no output"]
        raise CliFailure(f"generating the LCM types failed ({Path(argv[0]).name}): {last[0]}")


def types_dir() -> Path:
    """The cache directory holding ``lcm/remnant_lcm/*.lcm`` and ``python/remnant_lcm``
    for the current schema (generated on first use)."""
    if not SCHEMA.is_file():
        raise CliFailure(f"{SCHEMA} not found: the LCM types are generated from the source tree's schema")
    root = cache_root()
    d = root / f"lcm-{schema_hash()}"
    if (d / "python" / PACKAGE / "__init__.py").is_file():
        return d
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".lcm-", dir=root))
    except OSError:  # read-only home: a per-process directory
        root = Path(tempfile.gettempdir()) / f"remnant-{os.getuid()}"
        root.mkdir(parents=True, exist_ok=True)
        d = root / d.name
        if (d / "python" / PACKAGE / "__init__.py").is_file():
            return d
        tmp = Path(tempfile.mkdtemp(prefix=".lcm-", dir=root))
    try:
        _generate(tmp)
        try:
            tmp.rename(d)  # atomic; another process may have won the race
        except OSError:
            pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return d


@lru_cache(maxsize=1)
def lcm_types():
    """The generated ``remnant_lcm`` package (channel_telemetry_t, node_health_t,
    plant_truth_t, run_event_t)."""
    py = str(types_dir() / "python")
    if py not in sys.path:
        sys.path.insert(0, py)
    return importlib.import_module(PACKAGE)


def lcm_jar() -> Path:
    """The LCM Java library of the wheel (``share/java/lcm.jar`` beside the ``lcm`` module)."""
    try:
        import lcm
    except ImportError:
        raise CliFailure("the Python lcm module is missing (pip install lcm)") from None
    jar = Path(lcm.__file__).resolve().parents[1] / "share" / "java" / "lcm.jar"
    if not jar.is_file():
        raise LcmToolMissing(f"{jar} not found (the LCM wheel ships it; reinstall lcm)")
    return jar


def types_jar() -> Path:
    """``remnant_lcm.jar``: the Java classes of the types (``lcm-gen --java`` + ``javac``), for
    ``lcm-spy`` (``CLASSPATH=$(remnant telemetry --types-jar) lcm-spy``); cached like the Python."""
    d = types_dir()
    jar = d / "remnant_lcm.jar"
    if jar.is_file():
        return jar
    for tool in ("javac", "jar"):
        if shutil.which(tool) is None:
            raise LcmToolMissing(f"{tool} not found (a JDK is needed for the lcm-spy types jar: "
                                 "apt-get install openjdk-17-jdk-headless)")
    work = Path(tempfile.mkdtemp(prefix=".java-", dir=d))
    try:
        src, cls = work / "src", work / "classes"
        _run([lcm_tool("lcm-gen"), "--java", "--jpath", str(src),
              *sorted(str(p) for p in (d / "lcm" / PACKAGE).glob("*.lcm"))])
        _run(["javac", "-nowarn", "-cp", str(lcm_jar()), "-d", str(cls),
              *sorted(str(p) for p in (src / PACKAGE).glob("*.java"))])
        _run(["jar", "cf", str(work / jar.name), "-C", str(cls), "."])
        (work / jar.name).replace(jar)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return jar
