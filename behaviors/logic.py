"""MOOS-IvP logic conditions (lib_logic): `DEPLOY = true`, `(MODE == SURVEYING) and (LEG > 2)`.

Semantics follow MOOS's ParseNode:
- `=` compares strings exactly; `==` on strings is a field match on ':' (so `MODE == SURVEYING`
  matches `ACTIVE:SURVEYING`); on numbers both are equality.
- A condition on a variable that has never been posted is false, whatever the relation.
- A string compared with a number is compared numerically when it reads as a number, else false.
- The right side may name a variable as `$(VAR)`; quotes around literals are stripped.
Unlike MOOS, `and`/`or` do not need each side in parentheses (`or` binds looser than `and`).
"""

from __future__ import annotations

from fleetplan.errors import UserError

from behaviors.blackboard import is_number

_OPS = ("==", "!=", ">=", "<=", "=", ">", "<")
_BAD_VAR_CHARS = set('"<>=!()')


def field_match(a: str, b: str, sep: str = ":") -> bool:
    """MOOS strFieldMatch: the shorter ':'-list appears as consecutive fields of the longer."""
    if a not in b and b not in a:
        return False
    fa = [f.strip() for f in a.split(sep)]
    fb = [f.strip() for f in b.split(sep)]
    short, long_ = (fa, fb) if len(fa) < len(fb) else (fb, fa)
    n = len(short)
    return any(long_[j:j + n] == short for j in range(len(long_) - n + 1))


def _strip_quotes(s: str) -> str:
    return s[1:-1] if len(s) >= 2 and s[0] == '"' and s[-1] == '"' else s


def _compare(op: str, left, right) -> bool:
    if isinstance(left, str) and isinstance(right, str):
        left, right = _strip_quotes(left), _strip_quotes(right)
        if op == "=":
            return left == right
        if op == "==":
            return field_match(left, right)
    else:
        if isinstance(left, str):
            left = _strip_quotes(left)
            if not is_number(left):
                return False
            left = float(left)
        if isinstance(right, str):
            right = _strip_quotes(right)
            if not is_number(right):
                return False
            right = float(right)
        if op in ("=", "=="):
            return left == right
    if op == "!=":
        return left != right
    if op == "<":
        return left < right
    if op == "<=":
        return left <= right
    if op == ">":
        return left > right
    if op == ">=":
        return left >= right
    return False


def _depth_scan(s: str):
    depth = 0
    for i, c in enumerate(s):
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
        yield i, c, depth


def _legal_parens(s: str) -> bool:
    depth = 0
    for c in s:
        depth += (c == "(") - (c == ")")
        if depth < 0:
            return False
    return depth == 0


def _global_parens(s: str) -> bool:
    s = s.strip()
    return (len(s) >= 2 and s[0] == "(" and s[-1] == ")" and _legal_parens(s)
            and _legal_parens(s[1:-1]) and all(d > 0 for i, c, d in _depth_scan(s[:-1])))


def _split_word(s: str, word: str):
    """Split at the first top-level ` word ` (case-insensitive), or None."""
    low = s.lower()
    pat = f" {word} "
    depth = 0
    for i, c in enumerate(s):
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
        elif depth == 0 and c == " " and low.startswith(pat, i):
            return s[:i], s[i + len(pat):]
    return None


class _Node:
    __slots__ = ("kind", "a", "b", "op", "var", "rhs", "rhs_var")

    def eval(self, get) -> bool:
        k = self.kind
        if k == "cmp":
            left = get(self.var)
            if left is None:
                return False
            if self.rhs_var is not None:
                right = get(self.rhs_var)
                if right is None:
                    return False
            else:
                right = self.rhs
            return _compare(self.op, left, right)
        if k == "and":
            return self.a.eval(get) and self.b.eval(get)
        if k == "or":
            return self.a.eval(get) or self.b.eval(get)
        return not self.a.eval(get)

    def variables(self, out: list) -> None:
        if self.kind == "cmp":
            for v in (self.var, self.rhs_var):
                if v is not None and v not in out:
                    out.append(v)
        else:
            self.a.variables(out)
            if self.b is not None:
                self.b.variables(out)


def _parse(s: str) -> _Node:
    s = s.replace("\t", " ").strip()
    if not s or not _legal_parens(s):
        raise ValueError("unbalanced parentheses" if s else "empty condition")
    while _global_parens(s):
        s = s[1:-1].strip()
    for word in ("or", "and"):
        parts = _split_word(s, word)
        if parts:
            n = _Node()
            n.kind, n.a, n.b = word, _parse(parts[0]), _parse(parts[1])
            return n
    if s.startswith("!") and _global_parens(s[1:]):
        n = _Node()
        n.kind, n.a, n.b = "not", _parse(s[1:]), None
        return n
    for i, c, depth in _depth_scan(s):
        if depth != 0:
            continue
        for op in _OPS:
            if s.startswith(op, i):
                left, right = s[:i].strip(), s[i + len(op):].strip()
                if not left or _BAD_VAR_CHARS & set(left) or left.lower() in ("and", "or"):
                    raise ValueError(f"bad variable name '{left}'")
                if not right:
                    raise ValueError(f"nothing to compare {left} with")
                n = _Node()
                n.kind, n.op, n.var, n.a, n.b = "cmp", op, left, None, None
                n.rhs_var = None
                if right.startswith("$(") and right.endswith(")"):
                    n.rhs_var, n.rhs = right[2:-1].strip(), None
                elif is_number(right):
                    n.rhs = float(right)
                else:
                    lit = _strip_quotes(right)
                    if _BAD_VAR_CHARS & set(lit):
                        raise ValueError(f"bad literal '{right}'")
                    n.rhs = lit
                return n
    raise ValueError("no relation (=, ==, !=, <, <=, >, >=) found")


class Condition:
    """One parsed condition; `evaluate(lookup)` with lookup(var) -> float | str | None."""

    __slots__ = ("raw", "_node", "variables")

    def __init__(self, raw: str, *, path: str | None = None, line: int | None = None) -> None:
        self.raw = raw.strip()
        try:
            self._node = _parse(self.raw)
        except ValueError as exc:
            raise UserError(f"bad condition '{raw.strip()}': {exc}", path=path, line=line) from None
        vs: list[str] = []
        self._node.variables(vs)
        self.variables = tuple(vs)

    def evaluate(self, lookup) -> bool:
        return self._node.eval(lookup)

    def __repr__(self) -> str:
        return f"Condition({self.raw!r})"
