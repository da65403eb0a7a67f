"""BHV_Rendezvous: arrive on time, loitering off the slack instead of stopping."""


from behaviors.helm import Helm
from behaviors.objective import Domain
from behaviors.rendezvous import Rendezvous
from tests.test_helm_vehicle import KinematicVehicle, fly


def test_early_vehicle_loiters_and_arrives_on_time_without_stopping():
    rv = Rendezvous(name="rv", point=(200, 0), arrival_time=500.0, speed_min=0.8, speed_max=2.0,
                    loiter_radius=25, capture_radius=5, endflag="MET = true")
    helm = Helm([rv], domain=Domain(max_speed_mps=3.0))
    v = KinematicVehicle(heading_deg=90.0, speed_mps=1.0)
    modes, speeds = set(), []

    def each(h, t):
        modes.add(rv.mode)
        speeds.append(v.speed_mps)

    decs = fly(helm, v, 700.0, each=each, until=lambda h, t: not h.behaviors)
    assert helm.bb.get("MET") == "true"
    assert abs(helm.bb.get("RENDEZVOUS_ERROR")) <= 10.0     # within time_tolerance of 500 s
    assert "loiter" in modes
    assert min(speeds[20:]) >= 0.8 - 0.05                   # never below the minimum speed
    assert all(d.speed_mps >= 0.8 - 1e-9 for d in decs if d.ok)


def test_late_vehicle_goes_straight_at_full_speed():
    rv = Rendezvous(name="rv", point=(0, 300), arrival_time=100.0, speed_min=0.8, speed_max=2.0)
    helm = Helm([rv], domain=Domain(max_speed_mps=3.0))
    helm.bb.set_nav(0, 0, 0, 1.0)
    d = helm.step(0.0)
    assert d.speed_mps == 2.0 and abs(d.heading_deg) <= 1.0
