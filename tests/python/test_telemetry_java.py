"""lcm-spy decodes our channels: the Java types jar (``remnant telemetry --types-jar``) on the
classpath, lcm-spy's own type lookup (lcm.spy.LCMTypeDatabase, by fingerprint) finds and decodes
every message of a log written from Python. Headless: lcm-spy's window itself needs a display."""
from __future__ import annotations

import shutil
import subprocess

import lcm
import pytest

from remnant.telemetry.channels import CHANNEL_TELEMETRY, NODE_HEALTH, RUN_EVENT
from remnant.telemetry.types import lcm_jar, lcm_types, types_jar

pytestmark = pytest.mark.skipif(shutil.which("javac") is None or shutil.which("java") is None,
                                reason="no JDK (javac) here")

SPY_DECODE = r"""
import java.lang.reflect.Field;
import lcm.logging.Log;
import lcm.spy.LCMTypeDatabase;

public class SpyDecode {
    public static void main(String[] a) throws Exception {
        LCMTypeDatabase db = new LCMTypeDatabase();  // what lcm-spy uses: the classpath's types
        Log log = new Log(a[0], "r");
        while (true) {
            Log.Event e;
            try { e = log.readNext(); } catch (java.io.EOFException x) { break; }
            long fp = java.nio.ByteBuffer.wrap(e.data, 0, 8).getLong();
            Class<?> c = db.getClassByFingerprint(fp);
            if (c == null) { System.out.println(e.channel + " UNKNOWN"); continue; }
            Object m = c.getConstructor(byte[].class).newInstance((Object) e.data);
            Field f = c.getField("node");
            System.out.println(e.channel + " " + c.getSimpleName() + " node=" + f.get(m));
        }
    }
}
"""


def test_lcm_spy_type_database_decodes_our_log(tmp_path):
    t = lcm_types()
    log = tmp_path / "x.lcmlog"
    ev = lcm.EventLog(str(log), "w", overwrite=True)
    msgs = []
    for i, (chan, m) in enumerate([(CHANNEL_TELEMETRY, t.channel_telemetry_t()), (NODE_HEALTH, t.node_health_t()),
                                   (RUN_EVENT, t.run_event_t())]):
        m.node = 3 + i
        if chan == RUN_EVENT:
            m.text = "START accepted"
        ev.write_event(1000 + i, chan, m.encode())
        msgs.append(f"{chan} {type(m).__name__} node={3 + i}")
    ev.close()
    jar = types_jar()
    src = tmp_path / "SpyDecode.java"
    src.write_text(SPY_DECODE)
    r = subprocess.run(["java", "-cp", f"{lcm_jar()}:{jar}", str(src), str(log)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    decoded = [line for line in r.stdout.splitlines() if line.startswith("REMNANT_")]  # the rest: scan noise
    assert decoded == msgs, r.stdout + r.stderr
