"""Compact command frames for the acoustic link: what must reach a submerged vehicle in one slot.

A signed JSON command is 250-400 bytes; the modem carries 32 bytes per slot, one slot per TDMA
frame (8 s with seven vehicles and the ship), and one lost packet loses the message, so a JSON
ABORT would take ten frames and rarely arrive whole. The frame below is 19 bytes (24 for a
re-timing), authenticated with the fleet key by an HMAC-SHA256 truncated to 64 bits:

    0      magic 0xF1 (format 1)
    1      command code (COMMANDS)
    2      target: index of the vehicle in the plan, 0xFF = the whole fleet
    3..6   seq (uint32, the sender's sequence shared with its JSON messages: a replay in either
           form is one replay)
    7..10  t: send time, deciseconds since the plan epoch (int32)
    ...    arguments: RETIME: pass (uint8), shift of that pass's gate time (int32 ms, from the plan
           as first delivered)
    -8..   MAC = HMAC-SHA256(key, "fleetplan.compact/1" | fleet | 0 | sender | 0 | frame)[:8]

A 64-bit tag is forged with probability 2^-64 per attempt; at one frame per 8 s that is out of reach.
"""

from __future__ import annotations

import hashlib
import hmac
import struct

from fleetplan.bus.auth import Rejected

MAGIC = 0xF1
MAC_BYTES = 8
ALL = 0xFF
COMMANDS = {"DEPLOY": 1, "HOLD": 2, "RESUME": 3, "ABORT": 4, "RETURN": 5, "RETIME": 6}
NAMES = {v: k for k, v in COMMANDS.items()}
_HEAD = struct.Struct(">BBBIi")
_RETIME = struct.Struct(">Bi")
_DOMAIN = b"fleetplan.compact/1"


def _mac(key: bytes, fleet: str, sender: str, frame: bytes) -> bytes:
    msg = _DOMAIN + fleet.encode() + b"\0" + sender.encode() + b"\0" + frame
    return hmac.new(key, msg, hashlib.sha256).digest()[:MAC_BYTES]


def quantise_t(t: float) -> float:
    """The send time as a frame carries it (0.1 s): re-timings are computed from this value on
    both ends, so the dispatcher and every vehicle reach the same plan."""
    return round(float(t) * 10.0) / 10.0


def encode(key: bytes, fleet: str, sender: str, seq: int, t: float, command: str, target: int = ALL,
           *, pass_index: int | None = None, delta_s: float | None = None) -> bytes:
    code = COMMANDS[command]
    frame = _HEAD.pack(MAGIC, code, target, seq, int(round(quantise_t(t) * 10.0)))
    if command == "RETIME":
        frame += _RETIME.pack(int(pass_index), int(round(float(delta_s) * 1000.0)))
    return frame + _mac(key, fleet, sender, frame)


def decode(frame: bytes, key: bytes, fleet: str, sender: str, now: float, last_seq: dict[str, int], *,
           max_age_s: float = 60.0, seen: dict[str, set[int]] | None = None) -> dict:
    """The command in a frame, or `Rejected` (bad length, bad MAC, stale, replayed).

    `last_seq` (and `seen`, the sequence numbers accepted per sender) may be a
    `fleetplan.bus.auth.Verifier`'s, so the JSON and compact forms share one replay record.
    Frames come through the modem one at a time, in order: a frame must be newer than any
    message of its sender yet accepted."""
    if not isinstance(frame, (bytes, bytearray)) or len(frame) < _HEAD.size + MAC_BYTES:
        raise Rejected("compact frame too short")
    body, mac = bytes(frame[:-MAC_BYTES]), bytes(frame[-MAC_BYTES:])
    if body[0] != MAGIC:
        raise Rejected("not a compact frame")
    if not hmac.compare_digest(mac, _mac(key, fleet, sender, body)):
        raise Rejected("bad mac (forged compact frame or another fleet's key)")
    _, code, target, seq, t_ds = _HEAD.unpack_from(body)
    if code not in NAMES:
        raise Rejected(f"unknown compact command {code}")
    out = {"command": NAMES[code], "target": target, "seq": seq, "t": t_ds / 10.0, "sender": sender}
    if out["command"] == "RETIME":
        if len(body) != _HEAD.size + _RETIME.size:
            raise Rejected("malformed RETIME frame")
        k, ms = _RETIME.unpack_from(body, _HEAD.size)
        out.update(pass_index=k, delta_s=ms / 1000.0)
    if abs(out["t"] - now) > max_age_s:
        raise Rejected(f"stale ({out['t'] - now:+.1f} s)")
    if seq <= last_seq.get(sender, 0) or (seen is not None and seq in seen.get(sender, ())):
        raise Rejected(f"replayed (seq {seq} from {sender})")
    last_seq[sender] = seq
    if seen is not None:
        seen.setdefault(sender, set()).add(seq)
    return out
