"""The dry run's lockstep on the wire: one sample per tick to every agent, one small sample back from each.

Each tick the simulator publishes a `fleetplan.steps/1` object on `fleetplan/<fleet>/sim/steps`
carrying every vehicle's `fleetplan.step/2` (its readings and what reached it), and each agent
answers on `fleetplan/<fleet>/sim/<name>/act` with its actuators (`fleetplan.act/1`), both
tagged with the tick's number so a late answer is never taken for the next tick's.

A `fleetplan.step/2` carries the readings as the world's column blocks (`columns`: [stream,
column names, columns] per stream, as `sim_stub.world.World._take` hands them over), which the
agent reads as the in-process run's agents do (`Agent._read_columns`); `fleetplan.step/1`
carried them as [stream, row] pairs (`readings`), and is still read.

The object is ordinary JSON, readable whole by any session on the router, with one addition
that lets an agent read its own part without parsing the six others': `at` gives each
vehicle's step as the byte range [start, end) within the text of `steps`, which comes last:

    {"schema":"fleetplan.steps/1","t":12.5,"tick":50,"at":{"auv1":[1,1402],...},"steps":{"auv1":{...},...}}

Publish-subscribe rather than a query fanned out to every agent: no query state, no final
reply per agent, and the simulator wakes once, when the last answer is in (measured on the
bundled mission, see tests/bench/bench_fleet.py).
"""

from __future__ import annotations

import json
import math

from fleetplan.bus import messages
from fleetplan.vehicle_io import readings_from

try:        # the same JSON, ~8x faster to write and ~4x to read: a tick's readings are mostly floats
    import msgspec
except ImportError:             # pragma: no cover - msgspec is a dependency; plain json still works
    msgspec = None

SCHEMA = "fleetplan.steps/1"
_STEPS = b',"steps":'


def _json_dumps(obj) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


if msgspec is not None:
    def _number(obj):
        """A numpy scalar (the world's readings carry float64) written as json writes it."""
        if isinstance(obj, float):
            return float(obj)
        if hasattr(obj, "item"):
            return obj.item()
        raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")

    _encode = msgspec.json.Encoder(enc_hook=_number).encode
    _decode = msgspec.json.Decoder().decode
    _DecodeError = (ValueError, UnicodeDecodeError)       # msgspec.DecodeError is a ValueError

    def _loads(data: bytes):
        try:
            return _decode(data)
        except msgspec.DecodeError:
            # what msgspec refuses and json reads (NaN in a dying agent's final account): json's say
            return json.loads(data)

    def _dumps(obj) -> bytes:
        out = _encode(obj)
        # msgspec writes a NaN or infinity as null: where a null appears, json decides (and
        # refuses a non-finite number, as it always has)
        return _json_dumps(obj) if b"null" in out else out
else:                           # pragma: no cover
    _dumps, _loads = _json_dumps, json.loads
    _DecodeError = (ValueError, UnicodeDecodeError)


def encode_steps(t: float, tick: int, steps: dict[str, dict]) -> bytes:
    """One tick's steps for every vehicle, each findable by its byte range."""
    at: dict[str, list[int]] = {}
    parts = [b"{"]
    pos = 1
    for k, (name, step) in enumerate(steps.items()):
        lead = (b"," if k else b"") + _dumps(str(name)) + b":"
        body = _dumps(step)
        at[name] = [pos + len(lead), pos + len(lead) + len(body)]
        parts += (lead, body)
        pos += len(lead) + len(body)
    parts.append(b"}")
    head = _dumps({"schema": SCHEMA, "t": float(t), "tick": int(tick), "at": at})
    return head[:-1] + _STEPS + b"".join(parts) + b"}"


def decode_step(payload: bytes, name: str) -> tuple[int, dict | None]:
    """(tick, this vehicle's validated `fleetplan.step/1`, or None when the tick is not for it),
    or `messages.BadMessage`. Reads the header and the vehicle's own range only."""
    payload = bytes(payload)
    i = payload.find(_STEPS)
    try:
        head = _loads(payload[:i] + b"}") if i > 0 else None
    except _DecodeError:
        head = None
    if not isinstance(head, dict) or head.get("schema") != SCHEMA:
        raise messages.BadMessage(f"not a {SCHEMA} object")
    tick, at = head.get("tick"), head.get("at")
    if not isinstance(tick, int) or not isinstance(at, dict):
        raise messages.BadMessage(f"{SCHEMA}: 'tick' and 'at' are needed")
    span = at.get(name)
    if span is None:
        return tick, None
    base = i + len(_STEPS)
    try:
        a, b = (int(x) for x in span)
        step = _loads(payload[base + a: base + b])
    except (TypeError, *_DecodeError):
        raise messages.BadMessage(f"{SCHEMA}: no readable step for '{name}' at {span!r}") from None
    if isinstance(step, dict) and step.get("schema") == STEP:
        return tick, checked_step(step)
    return tick, messages.validate(step, expect="fleetplan.step/1")


STEP = "fleetplan.step/2"


def step_message(name: str, t: float, taken: list, inbox: list, *, want_report: bool, link: bool,
                 die: bool) -> dict:
    """Vehicle `name`'s `fleetplan.step/2` for the tick at `t`: `taken`, its readings as
    World._take's column blocks, go as they are (a tick's gyro rows are a few lists of floats,
    not a dict each), with the messages that reached it (`inbox`) and the tick's orders."""
    return {"schema": STEP, "vehicle": name, "t": t, "columns": taken, "inbox": inbox,
            "want_report": want_report, "link": link, "die": die}


def checked_step(step: dict) -> dict:
    """`step` (a decoded `fleetplan.step/2`) if its fields have the shapes the agent relies on
    (every column block [stream, names, one column per name, all of one length]), else
    `messages.BadMessage`."""
    t = step.get("t")
    if not (isinstance(step.get("vehicle"), str) and isinstance(t, (int, float)) and not isinstance(t, bool)
            and math.isfinite(t) and isinstance(step.get("inbox"), list)
            and isinstance(step.get("columns"), list)):
        raise messages.BadMessage(f"{STEP}: 'vehicle', 't', 'columns' and 'inbox' are needed")
    for block in step["columns"]:
        if not _is_block(block):
            raise messages.BadMessage(f"{STEP}: a column block is not [stream, names, columns]")
    return step


def _is_block(block) -> bool:
    if type(block) is not list or len(block) != 3:
        return False
    stream, names, cols = block
    if type(stream) is not str or type(names) is not list or type(cols) is not list or len(cols) != len(names):
        return False
    lengths = {len(c) if type(c) is list else -1 for c in cols}      # one length, every column a list
    return (len(lengths) == 1 and -1 not in lengths and ("t" in names or "t_received" in names)
            and all(type(x) is str for x in names))


def blocks_of_rows(rows: list) -> list:
    """A `fleetplan.step/1`'s [stream, row] pairs (in order of arrival) as column blocks of
    one row each, in the same order (arrival_order, a stable sort, keeps rows already in
    order where they are)."""
    return [(str(stream), tuple(row), [[v] for v in row.values()]) for stream, row in rows]


def rows_of(taken) -> list[list]:
    """Column blocks ([stream, column names, columns] per stream, as World._take gives them)
    as a `fleetplan.step/1`'s `readings`: [stream, row] pairs in order of arrival, the order
    of `fleetplan.vehicle_io.readings_from`."""
    return [[r.stream, r.row] for r in readings_from(taken)]


def encode_act(act: dict) -> bytes:
    """An agent's `fleetplan.act/1` as JSON (msgspec's, json's where a value is not finite:
    a dying agent's final account may carry NaN, which json writes and `decode_act` reads)."""
    out = _encode(act) if msgspec is not None else b"null"
    return out if b"null" not in out else json.dumps(act, separators=(",", ":")).encode()


def decode_act(payload: bytes) -> dict:
    """An agent's validated `fleetplan.act/1` (with its `tick`), or `messages.BadMessage`."""
    try:
        msg = _loads(payload)
    except _DecodeError:
        raise messages.BadMessage("not JSON") from None
    msg = messages.validate(msg, expect="fleetplan.act/1")
    if not isinstance(msg.get("tick"), int):
        raise messages.BadMessage("fleetplan.act/1: 'tick' is needed on the lockstep")
    return msg
