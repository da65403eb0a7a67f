"""Read and write MOOS-IvP behaviour files (`.bhv`), and build a Helm from one.

    bhv = parse_bhv(text, path="alpha.bhv")          # -> BhvFile (no behaviour built yet)
    helm = load_helm(bhv)                            # -> Helm, or UserError naming file:line
    text = write_bhv(helm)                           # MOOS syntax again

Syntax as pHelmIvP's Populator_BehaviorSet reads it: `//` and `#` comment lines, trailing `//`
comments, `\\` line continuation, `initialize VAR = value[, VAR2 = value2]` and `initialize_`
(posted only when the variable is not yet set), `set VAR = VALUE { conditions } [ELSE] ELSEVALUE`,
`Behavior = BHV_Kind { param = value ... }` with repeated keys kept in order, and braces on
their own line or at a line's end.  nsplug templates (`meta_*`, `plug_*`, `#include`, `<tag>`)
are refused unless `variables` are given to expand them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fleetplan.errors import UserError

from behaviors import nsplug
from behaviors.blackboard import format_value
from behaviors.modes import ModeEntry, ModeSet


@dataclass
class BehaviorSpec:
    kind: str
    line: int
    params: list[tuple[str, str, int]] = field(default_factory=list)   # (key, value, line)

    @property
    def name(self) -> str:
        for k, v, _ in self.params:
            if k.lower() == "name":
                return v
        return ""

    def values(self, key: str) -> list[str]:
        return [v for k, v, _ in self.params if k.lower() == key.lower()]


@dataclass
class BhvFile:
    path: str
    initialize: list[tuple[str, str, bool, int]] = field(default_factory=list)  # var, value, deferred, line
    modes: ModeSet = field(default_factory=ModeSet)
    behaviors: list[BehaviorSpec] = field(default_factory=list)
    undefined_macros: list[str] = field(default_factory=list)
    expanded: bool = False

    def unsupported(self) -> list[BehaviorSpec]:
        reg = registry()
        return [b for b in self.behaviors if b.kind not in reg]

    def variables_read(self) -> list[str]:
        out: list[str] = []
        for v in self.modes.variables():
            if v not in out:
                out.append(v)
        for b in self.behaviors:
            for cond in b.values("condition"):
                from behaviors.logic import Condition
                try:
                    for v in Condition(cond.replace(",", "=")).variables:
                        if v not in out:
                            out.append(v)
                except UserError:
                    pass
            for u in b.values("updates"):
                if u not in out:
                    out.append(u)
        return out

    def variables_posted(self) -> list[str]:
        out = [v for v, *_ in self.initialize]
        for m in self.modes.mode_vars():
            if m not in out:
                out.append(m)
        for b in self.behaviors:
            for k, v, _ in b.params:
                if k.lower().endswith("flag") and "=" in v:
                    var = v.split("=", 1)[0].strip()
                    if var and var not in out:
                        out.append(var)
        return out


def registry() -> dict:
    """Behaviour kind (e.g. "BHV_Waypoint") -> class, for every implemented behaviour."""
    from behaviors import (avoid, calibration_circle, depth, heading_speed, lanerun, loiter,
                           opregion, rendezvous, surface, timer, waypoint)
    reg = {}
    for mod in (waypoint, depth, heading_speed, loiter, opregion, avoid, surface, timer, lanerun,
                rendezvous, calibration_circle):
        for cls in getattr(mod, "BEHAVIORS", ()):
            reg[cls.kind] = cls
    return reg


def _strip_comment(line: str) -> str:
    i = line.find("//")
    return line if i < 0 else line[:i]


def _logical_lines(text: str):
    """(1-based line number, text) with backslash continuations joined (fileBufferSlash)."""
    buf, start = "", None
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip("\r")
        if start is None:
            start = n
        if line.rstrip().endswith("\\"):
            buf += line.rstrip()[:-1]
            continue
        yield start, buf + line
        buf, start = "", None
    if buf:
        yield start, buf


def parse_bhv(text: str, path: str = "<text>", variables: dict | None = None,
              reader=nsplug.file_reader) -> BhvFile:
    """Parse `.bhv` text; nsplug templates need `variables` (else UserError says so)."""
    undefined: list[str] = []
    expanded = False
    if nsplug.looks_like_template(text, path):
        if variables is None:
            raise UserError("is an nsplug template (meta_/plug_ file, #include, #ifdef or <tag>): "
                            "expand it first (nsplug FILE OUT VAR=value ...) or pass its variables "
                            "(fleetplan behaviors check FILE --var NAME=value)", path=path)
        text, undefined = nsplug.expand(text, variables, path, reader)
        expanded = True
    bf = BhvFile(path=path, undefined_macros=undefined, expanded=expanded)
    mode = "top"
    entry: ModeEntry | None = None
    spec: BehaviorSpec | None = None

    def close_set():
        nonlocal entry
        if entry is not None:
            bf.modes.entries.append(entry)
        entry = None

    def handle(line: str, n: int) -> None:
        nonlocal mode, entry, spec
        line = _strip_comment(line).strip()
        if not line:
            if mode == "misc-defined-ish":
                mode = "top"
            elif mode == "set-defined-ish":
                mode = "top"
                close_set()
            return
        if line == "{":
            if mode == "top":
                mode = "misc-defining"
            elif mode == "bhv-declared":
                mode = "bhv-defining"
            elif mode == "set-declared":
                mode = "set-defining"
            else:
                raise UserError("unexpected '{'", path=path, line=n)
            return
        if line == "}":
            if mode == "misc-defining":
                mode = "misc-defined-ish"
            elif mode == "bhv-defining":
                mode = "top"
                bf.behaviors.append(spec)
                spec = None
            elif mode == "set-defining":
                mode = "set-defined-ish"
            else:
                raise UserError("unexpected '}'", path=path, line=n)
            return
        low = line.lower()
        if mode in ("top", "misc-defined-ish", "set-defined-ish"):
            if low.startswith("initialize ") or low.startswith("initialize_ ") or low.startswith("initialize\t"):
                if mode == "set-defined-ish":
                    close_set()
                mode = "top"
                word, _, rest = line.partition(" ") if " " in line else line.partition("\t")
                deferred = word.lower() == "initialize_"
                for pair in _split_quoted(rest, ","):
                    var, eq, val = pair.partition("=")
                    var, val = var.strip(), val.strip()
                    if not eq or not var or " " in var or "\t" in var or not val:
                        raise UserError(f"bad initialize '{pair.strip()}' (want VAR = value)", path=path, line=n)
                    bf.initialize.append((var, val, deferred, n))
                return
            if low.startswith("behavior"):
                if mode == "set-defined-ish":
                    close_set()
                _, eq, kind = line.partition("=")
                kind = kind.strip()
                if not eq or not kind or " " in kind:
                    raise UserError(f"bad behaviour declaration '{line}' (want Behavior = BHV_Kind)",
                                    path=path, line=n)
                spec = BehaviorSpec(kind, n)
                mode = "bhv-declared"
                return
            if low.startswith("set ") or low.startswith("set\t"):
                if mode == "set-defined-ish":
                    close_set()
                rest = line[4:]
                var, eq, val = rest.partition("=")
                var, val = var.strip(), val.strip()
                if not eq or not var or not val or " " in var:
                    raise UserError(f"bad mode declaration '{line}' (want set VAR = VALUE)", path=path, line=n)
                entry = ModeEntry(var, val, line=n)
                mode = "set-declared"
                return
        if mode == "misc-defining":
            return
        if mode == "set-defined-ish":
            words = line.split()
            if len(words) == 2 and words[0].lower() == "else":
                words = words[1:]
            if len(words) != 1:
                raise UserError(f"bad mode else-value '{line}'", path=path, line=n)
            entry.else_value = words[0]
            close_set()
            mode = "top"
            return
        if mode == "bhv-defining":
            key, eq, val = line.partition("=")
            if not eq or not key.strip():
                raise UserError(f"bad behaviour parameter line '{line}' (want param = value)",
                                path=path, line=n)
            spec.params.append((key.strip(), val.strip(), n))
            return
        if mode == "set-defining":
            entry.add_condition(line, path=path, line=n)
            return
        raise UserError(f"unexpected line '{line}'", path=path, line=n)

    for n, raw in _logical_lines(text):
        line = raw.strip()
        if line.startswith("//") or line.startswith("#"):
            continue
        pre = post = ""
        if len(line) > 1 and line[0] in "{}":
            pre, line = line[0], line[1:]
        if len(line) > 1 and _strip_comment(line).rstrip().endswith(("{", "}")):
            body = _strip_comment(line).rstrip()
            if body.endswith("{") or body.count("}") > body.count("{"):
                post, line = body[-1], body[:-1]
        if pre:
            handle(pre, n)
        handle(line, n)
        if post:
            handle(post, n)
    if mode in ("set-defined-ish",):
        close_set()
    elif mode in ("bhv-declared", "bhv-defining"):
        raise UserError(f"behaviour {spec.kind} is not closed with '}}'", path=path, line=spec.line)
    elif mode in ("set-declared", "set-defining"):
        raise UserError(f"mode declaration for {entry.var} is not closed with '}}'", path=path, line=entry.line)
    return bf


def _split_quoted(text: str, sep: str) -> list[str]:
    out, cur, q = [], "", False
    for c in text:
        if c == '"':
            q = not q
        if c == sep and not q:
            out.append(cur)
            cur = ""
        else:
            cur += c
    out.append(cur)
    return [p for p in out if p.strip()]


def build_behavior(spec: BehaviorSpec, path: str = "<text>"):
    """The Behavior object for one block (UserError naming file:line for unknown kinds/params)."""
    cls = registry().get(spec.kind)
    if cls is None:
        raise UserError(f"behaviour type {spec.kind} ('{spec.name or '?'}') is not implemented "
                        f"(implemented: {', '.join(sorted(registry()))})", path=path, line=spec.line)
    b = cls()
    b.source = (path, spec.line)
    for key, val, n in spec.params:
        b.configure(key, val, path=path, line=n)
    b.check_config(path, spec.line) if hasattr(b, "check_config") else None
    return b


def load_helm(bhv: BhvFile, *, domain=None, blackboard=None, ownship: str = ""):
    """A Helm running every behaviour of the file; UserError on the first one it cannot run."""
    from behaviors.helm import Helm
    bad = bhv.unsupported()
    if bad:
        b = bad[0]
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        raise UserError(f"behaviour type {b.kind} ('{b.name or '?'}') is not implemented{more}",
                        path=bhv.path, line=b.line)
    behaviors = [build_behavior(s, bhv.path) for s in bhv.behaviors]
    names = set()
    for b in behaviors:
        if b.name in names:
            raise UserError(f"two behaviours named '{b.name}'", path=bhv.path, line=b.source[1])
        names.add(b.name)
    init = [(v, val, d) for v, val, d, _ in bhv.initialize]
    return Helm(behaviors, modes=bhv.modes, domain=domain, blackboard=blackboard,
                initialize=init, ownship=ownship)


def write_bhv(helm_or_file) -> str:
    """MOOS `.bhv` text for a Helm (its behaviours' configuration) or a parsed BhvFile."""
    lines = ["// written by fleetplan (behaviors.bhv)", ""]
    if isinstance(helm_or_file, BhvFile):
        init = [(v, val, d) for v, val, d, _ in helm_or_file.initialize]
        modes = helm_or_file.modes
        blocks = []
        for s in helm_or_file.behaviors:
            body = [f"Behavior = {s.kind}", "{"] + [f"  {k} = {v}" for k, v, _ in s.params] + ["}"]
            blocks.append("\n".join(body))
    else:
        init = [(v, val if isinstance(val, str) else format_value(val), d)
                for v, val, d in helm_or_file.initialize]
        modes = helm_or_file.modes
        blocks = [b.to_bhv() for b in helm_or_file.behaviors]
    for var, val, deferred in init:
        if not isinstance(val, str):
            val = format_value(val)
        lines.append(f"initialize{'_' if deferred else ''} {var} = {val}")
    if init:
        lines.append("")
    for e in modes.entries:
        lines.append(f"set {e.var} = {e.value} {{")
        for c in e.conditions:
            lines.append(f"  {c.raw}")
        lines.append("}" + (f" {e.else_value}" if e.else_value else ""))
        lines.append("")
    for blk in blocks:
        lines.append("//----------------------------------------------")
        lines.append(blk)
        lines.append("")
    return "\n".join(lines)


def read_bhv_file(path, variables: dict | None = None) -> BhvFile:
    """Read and parse a `.bhv` file from disk (the shell's convenience)."""
    from pathlib import Path
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise UserError(f"cannot read: {exc.strerror}", path=path) from None
    return parse_bhv(text, str(p), variables)
