"""Depth behaviours: ConstantDepth, MaxDepth, GoToDepth; PeriodicSurface; ConstantHeading."""

from behaviors.depth import ConstantDepth, GoToDepth, MaxDepth
from behaviors.heading_speed import ConstantHeading, ConstantSpeed
from behaviors.helm import Helm
from behaviors.objective import Domain
from behaviors.surface import PeriodicSurface
from tests.test_helm_vehicle import KinematicVehicle, fly

DOM = Domain(max_speed_mps=3.0, max_depth_m=60.0, optional=frozenset())
CRUISE = dict(duration="no-time-limit")


def cruise():
    return [ConstantHeading(name="h", heading=90, **CRUISE), ConstantSpeed(name="s", speed=1.5, **CRUISE)]


def test_constant_depth_is_the_decision_alone_and_loses_to_max_depth():
    helm = Helm(cruise() + [ConstantDepth(name="d", depth=20, **CRUISE)], domain=DOM)
    helm.bb.set_nav(0, 0, 90, 1.5, 0.0)
    assert helm.step(0.0).depth_m == 20.0
    helm = Helm(cruise() + [ConstantDepth(name="d", depth=20, **CRUISE),
                            MaxDepth(name="m", max_depth=12, tolerance=1, pwt=200)], domain=DOM)
    helm.bb.set_nav(0, 0, 90, 1.5, 0.0)
    assert helm.step(0.0).depth_m == 12.0


def test_go_to_depth_holds_each_level_its_time_then_completes():
    g = GoToDepth(name="g", depth="10,20:25,10", capture_delta=0.5, endflag="GTD_DONE = true")
    helm = Helm(cruise() + [g], domain=DOM)
    v = KinematicVehicle(heading_deg=90, speed_mps=1.5)
    targets = []
    decs = fly(helm, v, 400.0, each=lambda h, t: None, until=lambda h, t: g.state == "completed")
    targets = [d.depth_m for d in decs if d.depth_m]
    assert targets[0] == 10.0 and 25.0 in targets
    assert helm.bb.get("GTD_DONE") == "true"
    # 10 m reached at ~33 s (0.3 m/s), held 20 s, 25 m reached ~50 s later, held 10 s
    assert 100.0 < decs[-1].time_s < 130.0


def test_periodic_surface_comes_up_after_its_period_and_resumes_after_a_fix():
    ps = PeriodicSurface(name="ps", period=60, zero_speed_depth=0.5, max_time_at_surface=60,
                         ascent_speed=1.0, pwt=1000)
    helm = Helm(cruise() + [ConstantDepth(name="d", depth=10, **CRUISE), ps], domain=DOM)
    v = KinematicVehicle(heading_deg=90, speed_mps=1.5, depth_m=10.0)
    fix_at = []

    def each(h, t):
        if v.depth_m <= 0.5 and not fix_at:
            fix_at.append(t)
            h.post("GPS_UPDATE_RECEIVED", f"fix at {t:.1f}")

    decs = fly(helm, v, 150.0, each=each)
    before = [d.depth_m for d in decs if d.time_s < 59.0]
    assert set(before[1:]) == {10.0}
    assert fix_at and 60.0 < fix_at[0] < 60.0 + 10.0 / 0.3 + 2.0
    after = [d.depth_m for d in decs if d.time_s > fix_at[0] + 1.0]
    assert after and set(after) == {10.0}            # back to the survey depth after the fix
