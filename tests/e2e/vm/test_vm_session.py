"""The runner's operator modes: a persistent VM (--start/--attach/--status/--stop) and the
interactive shell (--shell), on the User-Mode Linux path (VM_MODE=uml, so on a host that has
SocketCAN too). Host-side tests: they call tests/e2e/vm/run as an operator would."""

from __future__ import annotations

import os
import pty
import select
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
RUN = str(HERE / "run")
WORK = HERE.parents[2]
ENV = {**os.environ, "VM_MODE": "uml", "VM_MEM": "512M"}


def vm(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [RUN, *args], env=ENV, capture_output=True, text=True, timeout=timeout,
        stdin=subprocess.DEVNULL, check=False,
    )


def processes_of(umid: str) -> list[int]:
    """Host pids whose command line carries umid=UMID (the UML kernel and its helpers)."""
    found = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                args = (p / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if f"umid={umid}".encode() in args:
                found.append(int(p.name))
    return found


def start(name: str) -> str:
    """--start VM NAME; returns its umid."""
    r = vm("--start", "--name", name)
    assert r.returncode == 0, r.stderr
    assert f"VM '{name}' is running" in r.stderr
    return (WORK / ".vm" / f"vm.{name}" / "umid").read_text().strip()


def stop(name: str, umid: str) -> None:
    r = vm("--stop", "--name", name)
    assert r.returncode == 0, r.stderr
    assert not (WORK / ".vm" / f"vm.{name}").exists()
    assert processes_of(umid) == []


@pytest.fixture(scope="module")
def session() -> Iterator[str]:
    """One persistent VM for the tests of this module that only attach to it."""
    name = f"pytest-{os.getpid()}"
    umid = start(name)
    try:
        yield name
    finally:
        stop(name, umid)


def test_status_says_running(session: str) -> None:
    r = vm("--status", "--name", session)
    assert r.returncode == 0
    assert f"VM '{session}': running" in r.stdout


def test_candump_of_one_attach_receives_cansend_of_the_next(session: str) -> None:
    r = vm("--attach", "--name", session, "sh", "-c",
           "candump -L vcan0 >/tmp/dump.log 2>&1 & echo $! >/tmp/dump.pid")
    assert r.returncode == 0, r.stderr
    r = vm("--attach", "--name", session, "cansend", "vcan0", "123#DEADBEEF")
    assert r.returncode == 0, r.stderr
    r = vm("--attach", "--name", session, "sh", "-c",
           "for i in 1 2 3 4 5 6 7 8 9 10; do grep -q 123#DEADBEEF /tmp/dump.log && break;"
           " sleep 0.2; done; kill $(cat /tmp/dump.pid); cat /tmp/dump.log")
    assert r.returncode == 0, r.stderr
    assert "vcan0 123#DEADBEEF" in r.stdout


def test_exit_status_and_streams_pass_through(session: str) -> None:
    assert vm("--attach", "--name", session, "false").returncode == 1
    r = vm("--attach", "--name", session, "sh", "-c", "echo out; echo err >&2; exit 7")
    assert (r.returncode, r.stdout, r.stderr) == (7, "out\n", "err\n")
    assert vm("--attach", "--name", session, "no-such-command-here").returncode == 127


def test_large_output_arrives_whole(session: str) -> None:
    r = vm("--attach", "--name", session, "seq", "30000")
    assert r.returncode == 0
    assert r.stdout == "".join(f"{i}\n" for i in range(1, 30001))


def test_command_starts_in_callers_cwd_with_remnant_env(session: str) -> None:
    r = subprocess.run([RUN, "--attach", "--name", session, "sh", "-c", 'pwd; echo "$REMNANT_X"'],
                       env={**ENV, "REMNANT_X": "it's passed"}, cwd=HERE, capture_output=True,
                       text=True, timeout=60, check=False)
    assert (r.returncode, r.stdout) == (0, f"{HERE}\n it's passed\n".replace("\n ", "\n"))


def test_interrupted_attach_stops_its_command(session: str) -> None:
    p = subprocess.Popen([RUN, "--attach", "--name", session, "sh", "-c", "echo up; exec sleep 300"],
                         env=ENV, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    assert p.stdout is not None
    assert p.stdout.readline() == "up\n"
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=10) == 143
    r = vm("--attach", "--name", session, "sh", "-c", "ps -e -o args | grep -c '^sleep 300' || true")
    assert r.stdout.strip() == "0"


def test_usage_errors_exit_2() -> None:
    assert vm("--attach").returncode == 2
    assert vm("--start", "--name", "bad name").returncode == 2
    assert vm("--status", "extra").returncode == 2


def test_attach_to_a_vm_that_is_not_running_exits_125() -> None:
    r = vm("--attach", "--name", f"never-started-{os.getpid()}", "true")
    assert r.returncode == 125
    assert "not running" in r.stderr


def test_two_named_vms_and_a_killed_one_is_cleaned_by_the_next_start() -> None:
    a, b = f"pytest-a-{os.getpid()}", f"pytest-b-{os.getpid()}"
    umid_a = start(a)
    umid_b = start(b)
    try:
        assert vm("--attach", "--name", a, "touch", "/tmp/only-in-a").returncode == 0
        assert vm("--attach", "--name", b, "test", "-e", "/tmp/only-in-a").returncode == 1
        os.kill(int((WORK / ".vm" / f"vm.{b}" / "pid").read_text()), signal.SIGKILL)
        time.sleep(0.3)
        r = vm("--status", "--name", b)
        assert r.returncode == 1 and "stale" in r.stdout
        assert vm("--attach", "--name", b, "true").returncode == 125
        assert vm("--status", "--name", a).returncode == 0
        r = vm("--start", "--name", b)
        assert r.returncode == 0, r.stderr
        assert len([ln for ln in r.stderr.splitlines() if "stale" in ln]) == 1
        assert processes_of(umid_b) == []  # the killed VM's helpers are gone
        umid_b = (WORK / ".vm" / f"vm.{b}" / "umid").read_text().strip()
        assert vm("--attach", "--name", b, "ip", "link", "show", "vcan0").returncode == 0
    finally:
        stop(a, umid_a)
        stop(b, umid_b)


def read_until(fd: int, want: bytes, seen: bytearray, timeout: float = 30) -> None:
    end = time.monotonic() + timeout
    while want not in seen:
        left = end - time.monotonic()
        assert left > 0, f"no {want!r} in {bytes(seen)!r}"
        if select.select([fd], [], [], left)[0]:
            try:
                seen += os.read(fd, 4096)
            except OSError:  # EIO: the other side closed
                break
    assert want in seen, f"no {want!r} in {bytes(seen)!r}"


def test_shell_through_a_pty_takes_commands_and_ctrl_c() -> None:
    pid, fd = pty.fork()
    if pid == 0:  # child: the runner on the pty, as an operator's terminal
        os.execve(RUN, [RUN, "--shell"], ENV)
    seen = bytearray()
    try:
        read_until(fd, b"(vm) ", seen)
        os.write(fd, b"echo vm-$((6*7))\n")
        read_until(fd, b"vm-42", seen)
        os.write(fd, b"sleep 30\n")
        time.sleep(0.5)
        os.write(fd, b"\x03")  # Ctrl-C reaches the foreground command in the VM
        os.write(fd, b"echo rc=$?; exit 3\n")
        read_until(fd, b"rc=130", seen)
        _, status = os.waitpid(pid, 0)
        pid = 0
        assert os.waitstatus_to_exitcode(status) == 3
    finally:
        if pid:
            os.kill(pid, signal.SIGTERM)
            os.waitpid(pid, 0)
        os.close(fd)
