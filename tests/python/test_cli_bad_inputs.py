"""Bad command lines, as a new user types them (issue 10): each gives exactly one stderr line
``remnant: error: ...``, no traceback, exit 2 for a usage error (found before any bus or file
is opened) or 1 for a runtime failure (no such bus, a missing input, an unwritable output).

Every case runs ``remnant`` in a subprocess, in a scratch directory holding ``afile`` (a regular
file, so ``afile/x`` can be neither read nor written, whoever runs the test) and two files
that are not numbers and with
``$REMNANT_BUS`` naming a bus that does not exist: a case that validation lets through fails on
the bus (exit 1) instead of touching a real one.
"""
from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

BIN = Path(sys.executable).with_name("remnant")
NOBUS = "nosuchcan9"
USAGE, RUNTIME = 2, 1

# (argv, exit code, a fragment of the one stderr line)
CASES = [
    # no command, unknown command or option
    ([], USAGE, "required: COMMAND"),
    (["nosuch"], USAGE, "invalid choice"),
    (["start", "--nosuch"], USAGE, "unrecognized arguments"),
    # the operator commands' common options: --node, --timeout, --channel(s)
    (["start", "--timeout", "nan"], USAGE, "--timeout: nan is not a finite number"),
    (["telemetry", "--duration", "nan"], USAGE, "--duration: nan is not a finite number"),
    (["telemetry", "--duration", "0"], USAGE, "--duration: 0 is not a finite number"),
    (["telemetry", "--bus", ""], USAGE, "is not a network interface name"),
    (["telemetry", "--bitrate", "0"], USAGE, "--bitrate: 0 is not a finite number"),
    (["telemetry", "--data-bitrate", "1e4"], USAGE, "--data-bitrate 10000 below --bitrate"),
    (["start", "--timeout", "inf"], USAGE, "--timeout"),
    (["start", "--timeout", "0"], USAGE, "--timeout: 0 is not"),
    (["stop", "--timeout", "-1"], USAGE, "--timeout: -1 is not"),
    (["abort", "--timeout", "soon"], USAGE, "'soon' is not a number"),
    (["start", "--node", "16"], USAGE, "--node: 16 is not in 0..15"),
    (["start", "--node", "-1"], USAGE, "--node: -1 is not in 0..15"),
    (["status", "--node", "x"], USAGE, "--node: 'x' is not a whole number"),
    (["start", "--channel", "-1"], USAGE, "--channel: -1 is not in 0..1023"),
    (["start", "--channel", "1e9"], USAGE, "--channel: '1e9' is not a whole number"),
    (["status", "--channels", "0"], USAGE, "--channels: '0' is not FIRST-LAST"),
    (["status", "--channels", "9-3"], USAGE, "--channels: 9-3 is not a range"),
    (["status", "--channels", "0-99999"], USAGE, "--channels"),
    (["stop", "--channel", "1", "--all"], USAGE, "not allowed with argument"),
    (["start", "--bus", NOBUS], RUNTIME, NOBUS),
    (["start", "--bus", ""], USAGE, "--bus: '' is not a network interface name"),
    (["status", "--bus", "../../etc"], USAGE, "is not a network interface name"),
    (["log", "-o", "x.blf", "--bus", "a-name-far-too-long"], USAGE, "is not a network interface name"),
    (["plant", "--bus", "vcan 0"], USAGE, "is not a network interface name"),
    (["run", "--bus", "a/b"], USAGE, "is not a network interface name"),
    (["status"], RUNTIME, NOBUS),
    (["status", "--watch", "--interval", "0"], USAGE, "--interval: 0 is not"),
    (["status", "--watch", "--interval", "nan"], USAGE, "--interval: nan"),
    (["status", "--watch", "--refreshes", "-1"], USAGE, "--refreshes: -1 is not"),
    (["clear", "--channels", "5-1"], USAGE, "--channels: 5-1 is not a range"),
    (["clear", "--node", "99"], USAGE, "--node: 99 is not in 0..15"),
    (["clear"], RUNTIME, NOBUS),
    # set / get
    (["set"], USAGE, "nothing to set"),
    (["set", "--param", "999", "1"], USAGE, "unknown parameter '999'"),
    (["set", "--param", "tol"], USAGE, "--param: expected 2 arguments"),
    (["set", "--param", "tol", "nan"], USAGE, "tol: 'nan' is not a number"),
    (["set", "--param", "tol", "5"], USAGE, "tol 5 outside"),
    (["set", "--param", "a0", "50kV"], USAGE, "a0"),
    (["set", "--param", "slew", "1 parsec"], USAGE, "unit 'parsec' not accepted"),
    (["set", "--param", "max_iter", "2.5"], USAGE, "a whole number"),
    (["set", "--target", "nan"], USAGE, "--target: nan is not a finite number"),
    (["set", "--target", "3"], USAGE, "--target: 3 is not"),
    (["set", "--law", "magic"], USAGE, "invalid choice: 'magic'"),
    (["set", "--target", "0.1", "--channel", "5"], RUNTIME, NOBUS),
    (["get"], USAGE, "nothing to get"),
    (["get", "--param", "nosuch"], USAGE, "unknown parameter 'nosuch'"),
    (["get", "--param", "tol", "--channel", "5000"], USAGE, "--channel: 5000 is not in 0..1023"),
    # shape
    (["shape", "--rows", "-4", "--flat", "0.1"], USAGE, "--rows: -4 is not in 1..1024"),
    (["shape", "--rows", "0", "--flat", "0.1"], USAGE, "--rows: 0 is not"),
    (["shape", "--rows", "3", "--channels-count", "256", "--flat", "0.1"], USAGE,
     "256 channels do not fill 3 rows"),
    (["shape", "--channels-count", "0", "--flat", "0.1"], USAGE, "--channels-count: 0 is not"),
    (["shape", "--zernike", "foo"], USAGE, "Zernike mode must be 'n,m' (e.g. 2,0) or a Noll index"),
    (["shape", "--zernike", "1,0"], USAGE, "no Zernike mode (n=1, m=0)"),
    (["shape", "--zernike", "999,1"], USAGE, "Zernike order n=999 above 40"),
    (["shape", "--flat", "5"], USAGE, "--flat: 5 is not"),
    (["shape", "--flat", "0.1", "--offset", "1.95", "--channels-count", "4"], USAGE,
     "shape leaves [-2, 2)"),
    (["shape", "--zernike", "2,0", "--amplitude", "inf"], USAGE, "--amplitude: inf"),
    (["shape", "--file", "missing.npy", "--channels-count", "4"], RUNTIME, "missing.npy: no such file"),
    (["shape", "--file", "afile", "--channels-count", "4"], USAGE, "holds 0 values"),
    (["shape", "--file", "words.txt", "--channels-count", "4"], USAGE, "words.txt: not a map of numbers"),
    (["shape", "--file", "junk.npy", "--channels-count", "4"], USAGE, "junk.npy: not a map of numbers"),
    (["table", "build", "--weights", "junk.npy", "-o", "t.bin"], USAGE, "junk.npy: cannot read a weight"),
    (["paper", "--weights", "words.txt"], USAGE, "words.txt: cannot read a weight"),
    (["shape"], USAGE, "one of the arguments --zernike --flat --file is required"),
    (["shape", "--zernike", "0"], USAGE, "Noll index 0 not in 1..861"),
    (["shape", "--zernike", "2,"], USAGE, "or a Noll index (e.g. 4)"),
    (["shape", "x.csv", "--flat", "0.1"], USAGE, "invalid choice: 'x.csv'"),
    (["shape", "set", "x.csv", "--flat", "0.1"], USAGE, "unexpected 'x.csv'"),
    (["shape", "save"], USAGE, "shape save needs a FILE"),
    (["shape", "save", "s.txt"], USAGE, "s.txt: a shape file is .csv or .json"),
    (["shape", "save", "s.csv", "--flat", "0.1"], USAGE, "shape save takes no --zernike"),
    (["shape", "save", "afile/s.csv"], RUNTIME, "afile is not a directory"),
    (["shape", "save", "s.csv"], RUNTIME, NOBUS),
    (["shape", "load", "missing.csv"], RUNTIME, "missing.csv: no such file"),
    (["shape", "load", "bad.csv"], USAGE, "bad.csv: row 1 lacks node, channel or target"),
    (["shape", "load", "good.csv"], RUNTIME, NOBUS),
    (["shape", "load", "far.csv"], USAGE, "far.csv: node 0 channel 5000 outside nodes 0..15, channels 0..1023"),
    (["shape", "load", "high.csv"], USAGE, "high.csv: target 7 of node 0 channel 1 outside [-2, 2)"),
    (["shape", "--layout", "missing.csv", "--flat", "0.1"], RUNTIME, "missing.csv: no such file"),
    (["shape", "--layout", "words.txt", "--flat", "0.1"], USAGE, "words.txt: not a layout file"),
    (["shape", "--layout", "good.csv", "--flat", "0.1"], USAGE, "missing x,y"),
    (["shape", "layout", "l.csv", "--nodes", "0,99"], USAGE, "--nodes: '0,99': node numbers must be 0..15"),
    (["shape", "layout", "l.csv", "--rows", "3"], USAGE, "256 channels do not fill 3 rows"),
    (["shape", "layout", "afile/l.csv"], RUNTIME, "afile is not a directory"),
    # run (the demo)
    (["run", "--channels", "0"], USAGE, "--channels: 0 is not in 1..1024"),
    (["run", "--channels", "99999"], USAGE, "--channels: 99999 is not"),
    (["run", "--zernike", "foo"], USAGE, "Zernike mode must be 'n,m'"),
    (["run", "--amplifiers", "0"], USAGE, "--amplifiers: 0 is not in 1..1024"),
    (["run", "--tick-us", "10"], USAGE, "--tick-us: 10 is not in 50..1000000"),
    (["run", "--node", "16"], USAGE, "--node: 16 is not"),
    (["run", "--timeout", "nan"], USAGE, "--timeout: nan"),
    (["run", "--amplitude", "3"], USAGE, "the shape leaves [-2, 2)"),
    (["run", "--measurement-timeout-ms", "-5"], USAGE, "--measurement-timeout-ms: -5"),
    (["run", "--measurement-timeout-ms", "1e12"], USAGE, "timeout_us 1e+15 outside"),
    (["run", "--law", "magic"], USAGE, "invalid choice: 'magic'"),
    (["run", "--plant-arg=--levels=1"], USAGE, "--levels: 1 is not in 2..8000"),
    (["run", "-o", "afile"], RUNTIME, "cannot write into afile: not a directory"),
    (["run", "-o", "afile/out"], RUNTIME, "afile is not a directory"),
    (["run"], RUNTIME, NOBUS),
    (["run", "--telemetry", "nowhere"], USAGE, "--telemetry: 'nowhere' is not an LCM URL"),
    (["run", "--zernike", "0"], USAGE, "Noll index 0 not in 1..861"),
    (["run", "--telemetry", "--channels", "0"], USAGE, "--channels: 0 is not"),
    # node (execs remnant-node; $REMNANT_NODE names no binary here), --version
    (["node", "--version"], RUNTIME, "node binary not found (nosuchnode)"),
    (["--nosuch"], USAGE, "required: COMMAND"),
    # monitor, report (owned by the telemetry work; their first cases)
    (["monitor", "--refresh", "0"], USAGE, "--refresh: 0 is not"),
    (["monitor", "--grid", "3"], USAGE, "--grid: '3' is not ROWSxCOLS"),
    (["monitor", "--log", "missing.lcm"], RUNTIME, "missing.lcm: no such file"),
    (["report"], USAGE, "give an lcm-logger file LOG, or --can-log FILE"),
    (["report", "missing.lcm"], RUNTIME, "missing.lcm: no such file"),
    (["report", "--worst", "99", "x.lcm"], USAGE, "--worst: 99 is not in 0..20"),
    (["monitor", "--layout", "missing.csv", "--once"], RUNTIME, "missing.csv: no such file"),
    (["monitor", "--grid", "0x16"], USAGE, "rows and columns must be in 1..64"),
    (["monitor", "--wait", "0"], USAGE, "--wait: 0 is not"),
    (["monitor", "--worst", "0"], USAGE, "--worst: 0 is not in 1..16384"),
    (["monitor", "--width", "10"], USAGE, "--width: 10 is not in 40..1000"),
    (["monitor", "--lcm-url", "nonsense"], USAGE, "--lcm-url: 'nonsense' is not an LCM URL"),
    (["monitor", "--log", "afile"], RUNTIME, "afile: no LCM events in it"),
    (["report", "--can-log", "x.pcap"], USAGE, "--can-log: 'x.pcap': a CAN log ends in"),
    (["report", "--grid", "3y3", "x.lcm"], USAGE, "--grid: '3y3' is not ROWSxCOLS"),
    (["report", "afile"], RUNTIME, "afile: no LCM events in it"),
    (["report", "--can-log", "missing.asc"], RUNTIME, "missing.asc: no such file"),
    # plant
    (["plant", "--bitrate", "0"], USAGE, "--bitrate: 0 is not"),
    (["plant", "--data-bitrate", "nan"], USAGE, "--data-bitrate: nan"),
    (["plant", "--data-bitrate", "1e5"], USAGE, "--data-bitrate 100000 below --bitrate"),
    (["plant", "--levels", "1"], USAGE, "--levels: 1 is not in 2..8000"),
    (["plant", "--levels", "1e9"], USAGE, "--levels: '1e9' is not a whole number"),
    (["plant", "--gain-spread", "5"], USAGE, "--gain-spread: 5 is not"),
    (["plant", "--gain-spread", "-0.1"], USAGE, "--gain-spread: -0.1 is not"),
    (["plant", "--offset-spread", "nan"], USAGE, "--offset-spread: nan"),
    (["plant", "--noise", "-1"], USAGE, "--noise: -1 is not"),
    (["plant", "--coupling", "1"], USAGE, "--coupling: 1 is not"),
    (["plant", "--tables", "0"], USAGE, "--tables: 0 is not"),
    (["plant", "--interface-depth", "-1"], USAGE, "--interface-depth: -1 is not"),
    (["plant", "--seed", "-1"], USAGE, "--seed: -1 is not"),
    (["plant", "--a-max", "0"], USAGE, "--a-max: 0 is not"),
    (["plant", "--channels-per-node", "0"], USAGE, "--channels-per-node: 0 is not"),
    (["plant", "--nodes", "0,99"], USAGE, "--nodes: '0,99': node numbers must be 0..15"),
    (["plant", "--nodes", "a"], USAGE, "--nodes: 'a' is not a comma list"),
    (["plant", "--nodes", ","], USAGE, "--nodes"),
    (["plant", "--sensor-lost", "999", "--channels-per-node", "4"], USAGE,
     "--sensor-lost names channels beyond the plant's 4"),
    (["plant", "--duration", "-1"], USAGE, "--duration: -1 is not"),
    (["plant", "--stats-interval", "nan"], USAGE, "--stats-interval: nan"),
    (["plant", "--weights-file", "missing.npy"], RUNTIME, "missing.npy: no such file"),
    (["plant", "--summary-json", "afile/s.json"], RUNTIME, "afile is not a directory"),
    (["plant", "--watchdog-ms", "-1"], USAGE, "--watchdog-ms: -1 is not"),
    (["plant", "--watchdog-ms", "nan"], USAGE, "--watchdog-ms: nan is not"),
    (["plant", "--watchdog-ms", "1e9"], USAGE, "--watchdog-ms: 1e9 is not"),
    (["plant", "--max-slew", "0"], USAGE, "--max-slew: 0 is not"),
    (["plant", "--max-slew", "70000"], USAGE, "--max-slew: 70000 is not"),
    (["plant", "--watchdog-slew", "1e9"], USAGE, "--watchdog-slew: 1e9 is not"),
    (["plant", "--truth-out", "-"], USAGE, "--truth-out: the truth is a file, not stdout"),
    (["plant", "--lcm-url", "nope"], USAGE, "--lcm-url: 'nope' is not an LCM URL"),
    (["plant", "--truth-out", "afile/t.csv"], RUNTIME, "afile"),
    (["plant"], RUNTIME, NOBUS),
    # log: formats python-can cannot write CAN FD in are refused up front
    (["log", "-o", "x.trc"], USAGE, "cannot log CAN FD to x.trc"),
    (["log", "-o", "x.csv"], USAGE, "cannot log CAN FD to x.csv"),
    (["log", "-o", "x.csv.gz"], USAGE, "cannot log CAN FD to x.csv.gz"),
    (["log", "-o", "x.blf.gz"], USAGE, "python-can cannot gzip .blf"),
    (["log", "-o", "x.foo"], USAGE, "cannot log CAN FD to x.foo (unknown log format)"),
    (["log", "-o", "x"], USAGE, "cannot log CAN FD to x "),
    (["log"], USAGE, "required: -o/--output"),
    (["log", "-o", "x.blf", "--rotate-mb", "-1"], USAGE, "--rotate-mb: -1 is not"),
    (["log", "-o", "x.blf", "--rotate-mb", "nan"], USAGE, "--rotate-mb: nan"),
    (["log", "-o", "x.asc.gz", "--rotate-mb", "5"], USAGE, "python-can rotates no .gz files"),
    (["log", "-o", "x.blf", "--duration", "inf"], USAGE, "--duration: inf"),
    (["log", "-o", "x.blf", "--count", "-3"], USAGE, "--count: -3 is not"),
    (["log", "-o", "x.blf", "--rcvbuf-mb", "0"], USAGE, "--rcvbuf-mb: 0 is not"),
    (["log", "-o", "x.blf", "--rcvbuf-mb", "1e9"], USAGE, "--rcvbuf-mb: 1e9 is not"),
    (["log", "-o", "afile/x.blf"], RUNTIME, "cannot write afile/x.blf: afile is not a directory"),
    (["log", "-o", "."], USAGE, "cannot log CAN FD to ."),
    (["log", "-o", "x.blf", "--summary-json", "afile/s.json"], RUNTIME, "afile is not a directory"),
    (["log", "-o", "x.blf"], RUNTIME, NOBUS),
    # table
    (["table"], USAGE, "required: ACTION"),
    (["table", "build", "--n", "0", "-o", "t.bin"], USAGE, "--n: 0 is not in 2..8000"),
    (["table", "build", "--n", "-5", "-o", "t.bin"], USAGE, "--n: -5 is not"),
    (["table", "build", "--a-max", "nan", "-o", "t.bin"], USAGE, "--a-max: nan"),
    (["table", "build", "--a-max", "5000", "-o", "t.bin"], USAGE, "--a-max: 5000 is not"),
    (["table", "build", "--gain", "0", "-o", "t.bin"], USAGE, "--gain: 0 is not"),
    (["table", "build", "--offset", "inf", "-o", "t.bin"], USAGE, "--offset: inf"),
    (["table", "build", "--n", "4", "--offset", "9", "-o", "t.bin"], USAGE, "offset 9 outside"),
    (["table", "build", "--weights", "missing.npy", "-o", "t.bin"], RUNTIME, "missing.npy: no such file"),
    (["table", "build", "--weights", "afile", "-o", "t.bin"], USAGE, "afile"),
    (["table", "build", "-o", "afile/t.bin"], RUNTIME, "cannot write afile/t.bin: afile is not a directory"),
    (["table", "build", "-o", "."], RUNTIME, "cannot write .: it is a directory"),
    (["table", "build"], USAGE, "required: -o/--output"),
    (["table", "info", "missing.bin"], RUNTIME, "missing.bin: no such file"),
    (["table", "info", "."], RUNTIME, ".: not a regular file"),
    # dbc
    (["dbc"], USAGE, "required: --node"),
    (["dbc", "--node", "16"], USAGE, "--node: 16 is not in 0..15"),
    (["dbc", "--node", "1", "-o", "afile/x.dbc"], RUNTIME, "afile is not a directory"),
    # paper
    (["paper", "--samples", "0"], USAGE, "--samples: 0 is not"),
    (["paper", "--n", "1"], USAGE, "--n: 1 is not in 2..8000"),
    (["paper", "--tol", "nan"], USAGE, "--tol: nan"),
    (["paper", "--tol", "0"], USAGE, "--tol: 0 is not"),
    (["paper", "--max-iter", "0"], USAGE, "--max-iter: 0 is not"),
    (["paper", "--noise", "-0.1"], USAGE, "--noise: -0.1 is not"),
    (["paper", "--seed", "-1"], USAGE, "--seed: -1 is not"),
    (["paper", "--weights", "missing.npy"], RUNTIME, "missing.npy: no such file"),
    (["paper", "--model", "missing.npy"], RUNTIME, "missing.npy: no such file"),
    (["paper", "--out", "afile"], RUNTIME, "cannot write into afile: not a directory"),
]


def _run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "REMNANT_BUS": NOBUS, "REMNANT_NODE": "nosuchnode", "PYTHONWARNINGS": "ignore"}
    return subprocess.run([str(BIN), *argv], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=60, stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Every case's CompletedProcess, run a few at a time (each is an interpreter start)."""
    cwd = tmp_path_factory.mktemp("bad_inputs")
    (cwd / "afile").write_text("")
    (cwd / "words.txt").write_text("one two three four")
    (cwd / "junk.npy").write_bytes(b"not numpy")
    (cwd / "bad.csv").write_text("node,channel\n0,1\n")
    (cwd / "good.csv").write_text("node,channel,target\n0,1,0.1\n")
    (cwd / "far.csv").write_text("node,channel,target\n0,5000,0.1\n")
    (cwd / "high.csv").write_text("node,channel,target\n0,1,7\n")
    with ThreadPoolExecutor(max_workers=4) as pool:
        done = list(pool.map(lambda c: _run(c[0], cwd), CASES))
    return {tuple(c[0]): r for c, r in zip(CASES, done)}, cwd


@pytest.mark.parametrize("argv, code, fragment", CASES, ids=[" ".join(c[0]) or "(none)" for c in CASES])
def test_bad_input_is_one_line_and_the_right_exit_code(results, argv, code, fragment):
    r = results[0][tuple(argv)]
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("remnant: error: "), r.stderr
    assert fragment in lines[0]
    assert r.returncode == code, (r.returncode, lines[0])


def test_nothing_is_created_by_a_refused_command_line(results):
    _, cwd = results
    assert sorted(p.name for p in cwd.iterdir()) == ["afile", "bad.csv", "far.csv", "good.csv", "high.csv", "junk.npy",
                                                  "words.txt"]


NODE_BINARY = Path(__file__).resolve().parents[2] / "build" / "firmware" / "port" / "linux" / "remnant-node"


@pytest.mark.skipif(not NODE_BINARY.exists(), reason="remnant-node not built")
def test_node_execs_remnant_node_with_its_exit_codes(tmp_path):
    """`remnant node ARGS` is remnant-node ARGS: its help (exit 0), its usage error (exit 2)."""
    env = {**os.environ, "REMNANT_NODE": str(NODE_BINARY)}
    r = subprocess.run([str(BIN), "node", "--help"], env=env, capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "remnant-node" in r.stdout
    r = subprocess.run([str(BIN), "node", "--nosuch"], env=env, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "--nosuch" in r.stderr


def test_version():
    from remnant import __version__
    from remnant.wire import PROTOCOL_VERSION

    r = subprocess.run([str(BIN), "--version"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and r.stdout.strip() == f"remnant {__version__} (CAN protocol {PROTOCOL_VERSION})"


def test_the_table_covers_every_command():
    from remnant.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    commands = set(sub.choices)
    assert commands <= {c[0][0] for c in CASES if c[0]}


# ------------------------------------------------------------------ log formats and CAN FD
def _fd_messages():
    import can

    return [can.Message(timestamp=1.0 + i, arbitration_id=0x120 + i, is_extended_id=False, is_fd=True,
                        bitrate_switch=bool(i % 2), error_state_indicator=(i == 2),
                        data=bytes(range(i, i + 64)), channel="vcan0") for i in range(3)]


def _write(path: Path, msgs) -> None:
    import can

    w = can.Logger(str(path))
    for m in msgs:
        w(m)
    w.stop()


@pytest.mark.parametrize("name", ["x.blf", "x.asc", "x.log", "x.asc.gz", "x.log.gz"])
def test_accepted_formats_keep_fd_frames_whole(tmp_path, name):
    import can

    from remnant.commands.log import log_file

    path = tmp_path / name
    assert log_file(str(path)) == str(path)
    msgs = _fd_messages()
    _write(path, msgs)
    back = list(can.LogReader(str(path)))
    assert [(m.arbitration_id, m.is_fd, m.bitrate_switch, m.error_state_indicator, bytes(m.data))
            for m in back] == \
        [(m.arbitration_id, True, m.bitrate_switch, m.error_state_indicator, bytes(m.data)) for m in msgs]


def test_txt_shows_the_fd_flags(tmp_path):
    path = tmp_path / "x.txt"
    _write(path, _fd_messages())
    lines = path.read_text().splitlines()
    assert len(lines) == 3 and all(" F " in ln for ln in lines) and " BS " in lines[1]


@pytest.mark.parametrize("name", ["x.csv", "x.trc"])
def test_refused_formats_do_lose_fd(tmp_path, name):
    """Why .csv and .trc are refused: python-can writes them without the FD frames or flags."""
    import argparse

    import can

    from remnant.commands.log import log_file

    path = tmp_path / name
    with pytest.raises(argparse.ArgumentTypeError):
        log_file(str(path))
    _write(path, _fd_messages())
    back = list(can.LogReader(str(path)))
    assert not any(m.is_fd for m in back)


# ------------------------------------------------------------------ failures while running
@pytest.mark.parametrize("exc, fragment", [
    ("can", "Transmit buffer full"),
    ("os", "Network is down"),
    ("multiline", "plant exited (2): first | second"),
])
def test_runtime_failures_are_one_line_and_exit_1(monkeypatch, capsys, exc, fragment):
    """A bus that goes away mid-command (python-can's CanError, an OSError from the socket) or a
    child's output quoted in a failure: still one line, exit 1."""
    import errno

    import can

    from remnant import cli
    from remnant.commands import status

    def boom(args):
        if exc == "can":
            raise can.CanOperationError("Transmit buffer full")
        if exc == "os":
            raise OSError(errno.ENETDOWN, os.strerror(errno.ENETDOWN))
        raise cli.CliFailure("plant exited (2): first\n\nsecond\n")

    monkeypatch.setattr(status, "run", boom)
    assert cli.main(["status"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("remnant: error: ") and fragment in err


def test_a_bug_is_not_hidden(monkeypatch):
    """Only the system's refusals become one-line errors; a programming error keeps its traceback."""
    from remnant import cli
    from remnant.commands import status

    def bug(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(status, "run", bug)
    with pytest.raises(ZeroDivisionError):
        cli.main(["status"])


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".txt"])
def test_accepted_formats_rotate(tmp_path, suffix):
    """--rotate-mb with every accepted uncompressed format (python-can rotates no .gz)."""
    from remnant.logger import make_writer

    w = make_writer(tmp_path / f"r{suffix}", rotate_mb=0.002)
    for _ in range(100):
        for m in _fd_messages():
            w(m)
    w.stop()
    files = list(tmp_path.glob(f"r*{suffix}"))
    assert files and sum(f.stat().st_size for f in files) > 1000
