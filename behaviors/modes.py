"""Hierarchical mode declarations (`set MODE = SURVEYING { MODE = ACTIVE ... } ELSE`), as ModeSet.

Entries are evaluated in file order each helm iteration.  An entry whose conditions all hold sets
its variable; one naming its own variable (`MODE = ACTIVE`) makes that value its parent, so the
posted value nests as `ACTIVE:SURVEYING`.  An entry that fails falls back to its else value only
while its parent conditions hold.  Each value set is seen by later entries in the same pass, so a
child matches its parent's fresh value; behaviours then match fields with `MODE == SURVEYING`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fleetplan.errors import UserError

from behaviors.logic import Condition


@dataclass
class ModeEntry:
    var: str
    value: str
    conditions: list[Condition] = field(default_factory=list)
    else_value: str = ""
    line: int | None = None
    prefix: str = ""
    _parent_flags: list[bool] = field(default_factory=list)

    def add_condition(self, text: str, *, path: str | None = None, line: int | None = None) -> None:
        cond = Condition(text, path=path, line=line)
        if "==" in text:
            # ModeEntry disallows '==' inside mode declarations (setAllowDoubleEquals(false)).
            raise UserError(f"mode condition '{text.strip()}' uses '=='; use '='", path=path, line=line)
        self.conditions.append(cond)
        self._parent_flags.append(False)
        left, _, right = text.partition("=")
        if left.strip() == self.var and right.strip() and not self.prefix and \
                not left.strip().endswith(("!", "<", ">")):
            self.prefix = right.strip()
            self._parent_flags[-1] = True

    @property
    def parent(self) -> str:
        return self.prefix.split(":")[-1] if self.prefix else ""


class ModeSet:
    def __init__(self, entries: list[ModeEntry] | None = None) -> None:
        self.entries: list[ModeEntry] = list(entries or [])

    def __bool__(self) -> bool:
        return bool(self.entries)

    def add(self, var: str, value: str, conditions=(), else_value: str = "") -> ModeEntry:
        """Programmatic `set VAR = VALUE { conditions } ELSE`."""
        e = ModeEntry(var, value, else_value=else_value)
        for c in conditions:
            e.add_condition(c)
        self.entries.append(e)
        return e

    def variables(self) -> list[str]:
        out: list[str] = []
        for e in self.entries:
            for c in e.conditions:
                for v in c.variables:
                    if v not in out:
                        out.append(v)
        return out

    def mode_vars(self) -> list[str]:
        out: list[str] = []
        for e in self.entries:
            if e.var not in out:
                out.append(e.var)
        return out

    def evaluate(self, lookup) -> dict[str, str]:
        """New values of the mode variables (only those set this pass), in one MOOS pass."""
        fresh: dict[str, str] = {}

        def get(var):
            return fresh[var] if var in fresh else lookup(var)

        for e in self.entries:
            ok = all(c.evaluate(get) for c in e.conditions)
            value = ""
            if ok:
                value = e.value
            elif e.else_value and all(c.evaluate(get) for c, p in zip(e.conditions, e._parent_flags) if p):
                value = e.else_value
            if value:
                fresh[e.var] = f"{e.prefix}:{value}" if e.prefix else value
        return fresh

    def describe(self) -> list[str]:
        """One line per mode value: `MODE: ACTIVE > SURVEYING` style paths."""
        lines = []
        for e in self.entries:
            path = (e.prefix + ":" if e.prefix else "") + e.value
            lines.append(f"{e.var} = {path}")
            if e.else_value:
                lines.append(f"{e.var} = " + (e.prefix + ":" if e.prefix else "") + e.else_value)
        return lines
