"""Shared fixtures: where the real data lives, and running the CLI as a user would."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import fleetplan  # noqa: F401  (settles MAVLink 2 before any test module imports pymavlink)

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("FLEETPLAN_SHARED", ROOT.parent / "shared"))
MISSIONS = ROOT / "missions"


def wait_until(cond, timeout_s: float = 5.0, poll_s: float = 0.02) -> bool:
    """Whether `cond()` came true within `timeout_s` (asked once more at the deadline)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(poll_s)
    return bool(cond())


def shared_path(*parts: str) -> Path:
    """A file under ../shared/data, or skip the test when this clone has no ../shared."""
    p = SHARED.joinpath("data", *parts)
    if not p.exists():
        pytest.skip(f"needs {p} (the project's shared data; not in a user's clone)")
    return p


@pytest.fixture
def run_cli(tmp_path):
    """Run `python -m fleetplan ARGS` in a subprocess; returns CompletedProcess (text)."""

    def run(*args: str, cwd: Path | None = None, timeout: float = 300, check: bool = False):
        proc = subprocess.run([sys.executable, "-m", "fleetplan", *map(str, args)],
                              cwd=cwd or tmp_path, capture_output=True, text=True, timeout=timeout)
        if check and proc.returncode != 0:
            raise AssertionError(f"fleetplan {' '.join(map(str, args))} exited {proc.returncode}:\n"
                                 f"{proc.stdout}\n{proc.stderr}")
        return proc

    return run
