"""plan.png: a real picture, rendered headless."""

from __future__ import annotations

import dataclasses
import struct

from fleetplan.exports import picture
from fleetplan.plan import VehiclePlan
from tests.plan_fixtures import synthetic_plan, synthetic_spec


def png_size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def test_png_is_written_with_readable_dimensions_and_content(tmp_path):
    picture.write(synthetic_plan(), synthetic_spec(), tmp_path)
    p = tmp_path / "plan.png"
    w, h = png_size(p)
    assert w >= 1200 and h >= 600
    assert p.stat().st_size > 40_000       # a blank figure of this size compresses to a few kB


def test_png_renders_a_large_fleet_without_a_spec(tmp_path):
    """Fifteen vehicles (legend moves out of the way) and no spec (title from the plan)."""
    base = synthetic_plan()
    many = []
    for k in range(15):
        src = base.vehicles[k % 2]
        wps = tuple(dataclasses.replace(w, east=w.east + 6.0 * (k // 2)) for w in src.waypoints)
        many.append(VehiclePlan(f"auv{k + 1}", wps))
    plan = dataclasses.replace(base, vehicles=tuple(many))
    picture.write(plan, None, tmp_path)
    w, h = png_size(tmp_path / "plan.png")
    assert w >= 1200 and h >= 600
