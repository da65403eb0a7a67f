"""A small nsplug: expand MOOS mission templates (`meta_*.bhv`, `plug_*.bhv`) with given values.

Supported: `$(VAR)`, `$(VAR:=default)`, `%(VAR)` (upper-cased value), `#define VAR value`,
`#include FILE` and `#include FILE <tag>` (only the `<tag>` section), `#ifdef` / `#ifndef` /
`#elseifdef` / `#else` / `#endif` with `VAR` or `VAR value` tests joined by `||` or `&&`.
Macros with no value are left as written and listed, as nsplug does without `--strict`.
"""

from __future__ import annotations

import re
from pathlib import Path

from fleetplan.errors import UserError

_MACRO = re.compile(r"([$%])\(([A-Za-z0-9_]+)(?::=([^)]*))?\)")
DIRECTIVES = ("#include", "#ifdef", "#ifndef", "#elseifdef", "#else", "#endif", "#define")


def looks_like_template(text: str, path: str = "") -> bool:
    name = Path(path).name.lower()
    base = name.rsplit("__", 1)[-1]
    if base.startswith(("meta_", "plug_", "plugs_")):
        return True
    for line in text.splitlines():
        s = line.strip()
        if s.startswith(DIRECTIVES) or s.startswith("<tag>"):
            return True
    return False


def _cond(expr: str, defs: dict[str, str]) -> bool:
    if "||" in expr:
        return any(_cond(e, defs) for e in expr.split("||"))
    if "&&" in expr:
        return all(_cond(e, defs) for e in expr.split("&&"))
    parts = expr.split(None, 1)
    if not parts:
        return False
    var = parts[0]
    if var not in defs:
        return False
    return len(parts) == 1 or defs[var] == parts[1].strip()


def expand(text: str, variables: dict[str, str], path: str = "<text>", reader=None,
           _depth: int = 0) -> tuple[str, list[str]]:
    """(expanded text, names of macros left undefined)."""
    if _depth > 10:
        raise UserError("nsplug #include nested too deeply", path=path)
    defs = {k: str(v) for k, v in variables.items()}
    undefined: list[str] = []
    out: list[str] = []
    stack: list[list[bool]] = []   # [taking, any_branch_taken]

    def active() -> bool:
        return all(t for t, _ in stack)

    def sub(line: str) -> str:
        def rep(m):
            sigil, name, default = m.group(1), m.group(2), m.group(3)
            if name in defs:
                v = defs[name]
            elif default is not None:
                v = default
            else:
                if name not in undefined:
                    undefined.append(name)
                return m.group(0)
            return v.upper() if sigil == "%" else v
        return _MACRO.sub(rep, line)

    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        word = s.split(None, 1)[0] if s else ""
        rest = s[len(word):].strip()
        if word in ("#ifdef", "#ifndef"):
            ok = _cond(sub(rest), defs)
            ok = (not ok) if word == "#ifndef" else ok
            stack.append([ok, ok])
            continue
        if word == "#elseifdef":
            if not stack:
                raise UserError("#elseifdef without #ifdef", path=path, line=lineno)
            ok = not stack[-1][1] and _cond(sub(rest), defs)
            stack[-1] = [ok, stack[-1][1] or ok]
            continue
        if word == "#else":
            if not stack:
                raise UserError("#else without #ifdef", path=path, line=lineno)
            stack[-1] = [not stack[-1][1], True]
            continue
        if word == "#endif":
            if not stack:
                raise UserError("#endif without #ifdef", path=path, line=lineno)
            stack.pop()
            continue
        if not active():
            continue
        if word == "#define":
            parts = rest.split(None, 1)
            if parts:
                defs[parts[0]] = sub(parts[1]) if len(parts) > 1 else ""
            continue
        if word == "#include":
            target = sub(rest)
            tag = None
            m = re.match(r'"?([^"<\s]+)"?\s*(<[^>]+>)?', target)
            if not m:
                raise UserError(f"bad #include '{rest}'", path=path, line=lineno)
            fname, tag = m.group(1), m.group(2)
            if reader is None:
                raise UserError(f"#include {fname}: no way to read included files here", path=path, line=lineno)
            try:
                inc_text, inc_path = reader(fname, path)
            except OSError as exc:
                raise UserError(f"#include {fname}: {exc}", path=path, line=lineno) from None
            if tag:
                inc_text = _tag_section(inc_text, tag)
            sub_text, sub_undef = expand(inc_text, defs, inc_path, reader, _depth + 1)
            undefined.extend(u for u in sub_undef if u not in undefined)
            out.extend(sub_text.splitlines())
            continue
        if s.startswith("<tag>"):
            continue
        out.append(sub(line))
    if stack:
        raise UserError("#ifdef without #endif", path=path)
    return "\n".join(out) + "\n", undefined


def _tag_section(text: str, tag: str) -> str:
    keep, lines = False, []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("<tag>"):
            keep = s[len("<tag>"):].strip() == tag
            continue
        if keep:
            lines.append(line)
    return "\n".join(lines)


def file_reader(name: str, including_path: str):
    """Read an #include'd file relative to the including file (the one I/O edge here)."""
    base = Path(including_path).parent if including_path and not including_path.startswith("<") else Path(".")
    p = (base / name)
    return p.read_text(encoding="utf-8", errors="replace"), str(p)
