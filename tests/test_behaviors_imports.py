"""behaviors/ stays free of Zenoh, the simulator and fleetplan's I/O."""

import subprocess
import sys


def test_importing_behaviors_pulls_in_no_bus_simulator_or_io_modules():
    code = ("import sys, behaviors; bad = [m for m in sys.modules if m.split('.')[0] in ('zenoh', 'sim_stub')"
            " or (m.startswith('fleetplan.') and m != 'fleetplan.errors')]; print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
