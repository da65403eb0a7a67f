"""Timing optimisation of a survey plan with CasADi (Opti stack, IPOPT).

`optimise(plan, spec, track)` returns the least-energy plan with the same measurement legs
(and, for a ship on an untimed route with `[ship] speed_mps`, the shortest survey the fleet
can support); `retime(plan, spec, t_now=, pass_index=, t_gate_new=)` re-times the legs not yet
flown when the ship will reach a gate early or late. See docs/timing.md.
"""

from fleetplan.timing.energy import best_range_speed_mps, plan_energy_j, power_w
from fleetplan.timing.optimiser import optimise
from fleetplan.timing.problem import TimingProblem, TimingResult, solve_timing
from fleetplan.timing.retime import retime

__all__ = ["TimingProblem", "TimingResult", "best_range_speed_mps", "optimise", "plan_energy_j",
           "power_w", "retime", "solve_timing"]
