"""Faults injected into dry runs: `lose:NAME@T`, `mute:NAME@T+D`, `ship-late:D@PASS`.

- lose: the vehicle's agent dies at sim time T (its process exits, its liveliness token goes,
  its vehicle stops and floats up);
- mute: the vehicle's link is cut for D seconds from T (no messages either way; it carries on);
- ship-late: the ship reaches pass PASS's gate D seconds late (negative: early).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from fleetplan.errors import UserError

_NUM = r"[-+]?\d+(?:\.\d*)?"
_LOSE = re.compile(rf"^lose:([A-Za-z0-9_-]+)@({_NUM})$")
_MUTE = re.compile(rf"^mute:([A-Za-z0-9_-]+)@({_NUM})\+({_NUM})$")
_LATE = re.compile(rf"^ship-late:({_NUM})@(\d+)$")


@dataclass(frozen=True)
class Fault:
    kind: str                 # "lose", "mute", "ship-late"
    vehicle: str | None = None
    t_s: float | None = None
    duration_s: float | None = None
    late_s: float | None = None
    pass_index: int | None = None

    def text(self) -> str:
        if self.kind == "lose":
            return f"lose:{self.vehicle}@{self.t_s:g}"
        if self.kind == "mute":
            return f"mute:{self.vehicle}@{self.t_s:g}+{self.duration_s:g}"
        return f"ship-late:{self.late_s:g}@{self.pass_index}"


def parse_fault(text: str) -> Fault:
    s = (text or "").strip()
    if m := _LOSE.match(s):
        return Fault("lose", vehicle=m.group(1), t_s=float(m.group(2)))
    if m := _MUTE.match(s):
        d = float(m.group(3))
        if d <= 0:
            raise UserError(f"fault '{s}': the mute duration must be positive", key="fault")
        return Fault("mute", vehicle=m.group(1), t_s=float(m.group(2)), duration_s=d)
    if m := _LATE.match(s):
        return Fault("ship-late", late_s=float(m.group(1)), pass_index=int(m.group(2)))
    raise UserError(f"fault '{s}' is not lose:NAME@T, mute:NAME@T+D or ship-late:D@PASS", key="fault")


def check_faults(faults: list[Fault], vehicles: list[str], passes: list[int]) -> None:
    for f in faults:
        if f.vehicle is not None and f.vehicle not in vehicles:
            raise UserError(f"fault '{f.text()}': no vehicle '{f.vehicle}' in the plan "
                            f"({', '.join(vehicles)})", key="fault")
        if f.kind == "ship-late" and f.pass_index not in passes:
            raise UserError(f"fault '{f.text()}': the plan has no pass {f.pass_index}", key="fault")


def sim_overrides(faults: list[Fault]) -> dict:
    """The simulator configuration a set of faults needs (the ship's lateness per pass)."""
    late = [{"pass": f.pass_index, "late_s": f.late_s} for f in faults if f.kind == "ship-late"]
    return {"ship": {"late_s": late}} if late else {}


def muted(faults: list[Fault], name: str, t: float) -> bool:
    return any(f.kind == "mute" and f.vehicle == name and f.t_s <= t < f.t_s + f.duration_s for f in faults)


def lose_time(faults: list[Fault], name: str) -> float | None:
    ts = [f.t_s for f in faults if f.kind == "lose" and f.vehicle == name]
    return min(ts) if ts else None
