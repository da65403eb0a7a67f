"""BHV_CalibrationCircle: a full heading circle at depth and radius."""

import math

from behaviors.calibration_circle import CalibrationCircle
from behaviors.helm import Helm
from behaviors.objective import Domain
from tests.test_helm_vehicle import KinematicVehicle, fly


def test_circle_covers_every_heading_at_the_radius_and_depth_then_completes():
    cc = CalibrationCircle(name="cal", center=(0, 100), radius=30, speed=1.5, depth=5,
                           endflag="CAL_DONE = true")
    helm = Helm([cc], domain=Domain(max_speed_mps=3.0, max_depth_m=50.0, optional=frozenset()))
    v = KinematicVehicle(heading_deg=0.0, speed_mps=1.5, depth_m=5.0, turn_rate_dps=15)
    samples = []
    fly(helm, v, 600.0, each=lambda h, t: samples.append((cc._on_circle, v.heading_deg,
                                                           math.hypot(v.x_m, v.y_m - 100), v.depth_m)),
        until=lambda h, t: not h.behaviors)
    assert helm.bb.get("CAL_DONE") == "true"
    on = [s for s in samples if s[0]]
    bins = {int(h // 10) for _, h, _, _ in on}
    assert len(bins) == 36                                  # all 36 ten-degree heading bins
    radial_err = [abs(r - 30.0) for _, _, r, _ in on[50:]]  # after joining the circle
    assert sum(radial_err) / len(radial_err) < 2.0
    assert max(abs(d - 5.0) for *_, d in on) < 0.1
    assert cc.turned_deg >= 360.0


def test_default_direction_is_counter_clockwise_as_in_the_paper():
    cc = CalibrationCircle(name="cal", center=(0, 0), radius=30, speed=1.5)
    helm = Helm([cc], domain=Domain(max_speed_mps=3.0))
    helm.bb.set_nav(30.0, 0.0, 0.0, 1.5)            # on the circle, due east of the centre
    d = helm.step(0.0)
    # counter-clockwise seen from above: heading north-west-ish from the east point
    assert 270.0 < d.heading_deg or d.heading_deg < 20.0
    cw = CalibrationCircle(name="cal", center=(0, 0), radius=30, speed=1.5, clockwise=True)
    helm = Helm([cw], domain=Domain(max_speed_mps=3.0))
    helm.bb.set_nav(30.0, 0.0, 180.0, 1.5)
    assert 160.0 < helm.step(0.0).heading_deg < 270.0
