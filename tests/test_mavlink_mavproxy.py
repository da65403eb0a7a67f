"""MAVProxy (a ground station nobody here wrote) uploads the planner's `NAME.waypoints` to our
simulated vehicle and downloads it back; the file it saves equals the export to its 6 decimals.
MAVProxy is driven through its standard input once it has detected the vehicle."""

import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from fleetplan.exports import wpl
from tests.mavlink_helpers import sim_vehicle
from tests.plan_fixtures import synthetic_plan, synthetic_spec

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")


class Console:
    """MAVProxy's stdin/stdout, with a wait for a line."""

    def __init__(self, args, cwd):
        self.proc = subprocess.Popen([MAVPROXY, *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1, cwd=cwd)
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def send(self, cmd: str) -> None:
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()

    def wait_for(self, text: str, timeout_s: float, start: int = 0) -> int:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for i in range(start, len(self.lines)):
                if text in self.lines[i]:
                    return i + 1
            time.sleep(0.05)
        raise AssertionError(f"MAVProxy never printed {text!r}; it said:\n" + "\n".join(self.lines[-30:]))

    def close(self):
        self.proc.terminate()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)


def _rows(path: Path) -> list[list[float]]:
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    return [[float(v) for v in line.split("\t")] for line in lines[1:] if line.strip()]


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy not installed (pip install mavproxy)")
def test_mavproxy_uploads_the_export_and_saves_it_back_unchanged(tmp_path):
    export = wpl.write(synthetic_plan(), synthetic_spec(), tmp_path)[0]
    saved = tmp_path / "saved.waypoints"
    with sim_vehicle() as (dev, sub):
        mp = Console([f"--master={dev}", "--nodtr", "--streamrate=-1", "--default-modules=wp",
                      f"--state-basedir={tmp_path}"], cwd=tmp_path)
        try:
            at = mp.wait_for("Detected vehicle", 15)
            mp.send(f"wp load {export}")
            at = mp.wait_for("Sent all", 10, at)
            held = list(sub.server.items)
            mp.send("wp list")
            at = mp.wait_for("Requesting", 10, at)
            at = mp.wait_for("Saved", 10, at)
            mp.send(f"wp save {saved}")
            mp.wait_for(f"to {saved}", 10, at)
        finally:
            mp.close()
    want, got = _rows(export), _rows(saved)
    # what the vehicle was sent: MAVProxy truncates degrees to 1e-7 (1.1 cm), we round
    assert len(held) == len(want)
    for row, it in zip(want, held):
        assert (it.seq, it.frame, it.command) == (row[0], row[2], row[3])
        if it.is_global:
            assert abs(it.lat - row[8]) <= 1.01e-7 and abs(it.lon - row[9]) <= 1.01e-7
        assert abs(it.z - row[10]) < 1e-5
    assert len(got) == len(want)
    for a, b in zip(want, got):
        # MAVProxy writes %f (6 decimals: 0.5e-6 of rounding) of degrees it truncated to 1e-7;
        # float32 params and altitudes (metres) survive to well inside that
        assert a[:4] == b[:4] and a[11] == b[11]
        assert max(abs(x - y) for x, y in zip(a[4:11], b[4:11])) <= 0.6e-6 + 1e-9, (a, b)
