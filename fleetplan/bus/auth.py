"""Authenticated messages: HMAC-SHA256 with a per-fleet key, a timestamp and a sequence number.

A signed payload is the message's own JSON object with an `auth` member
`{"fleet", "sender", "seq", "t", "mac"}`; the MAC covers the canonical JSON of everything but
`auth.mac`, so a reader without the key still sees every field (an operator's console), and a
receiver rejects forged, stale, replayed or other-fleet messages.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import threading
from dataclasses import dataclass, field
from pathlib import Path

from fleetplan.errors import UserError

KEY_BYTES = 32


def canonical(obj: dict) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False).encode()


def generate_key_file(path: str | Path) -> bytes:
    """A new random fleet key, written hex-encoded with owner-only permissions."""
    key = secrets.token_bytes(KEY_BYTES)
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(key.hex() + "\n")
    return key


def load_key(path: str | Path) -> bytes:
    path = Path(path)
    try:
        text = path.read_text().strip()
    except OSError as exc:
        raise UserError(f"cannot read fleet key: {exc.strerror or exc}", path=path) from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise UserError("fleet key must be hex (as `fleetplan keygen` writes it)", path=path, line=1) from None
    if len(key) < 16:
        raise UserError(f"fleet key is {len(key)} bytes; at least 16 are needed", path=path, line=1)
    return key


class Rejected(Exception):
    """Why a message was not accepted: counted and logged by the receiver, never fatal."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class Signer:
    key: bytes
    fleet: str
    sender: str
    seq: int = 0

    def sign(self, message: dict, t: float) -> bytes:
        self.seq += 1
        body = {k: v for k, v in message.items() if k != "auth"}
        body["auth"] = {"fleet": self.fleet, "sender": self.sender, "seq": self.seq, "t": float(t)}
        mac = hmac.new(self.key, canonical(body), hashlib.sha256).hexdigest()
        body["auth"]["mac"] = mac
        return canonical(body)


@dataclass
class Verifier:
    """Checks MAC, fleet, freshness (|t_msg - now| <= max_age_s) and replay.

    Replay uses a sliding window per sender (as IPsec does): Zenoh may run two subscriptions'
    callbacks on different threads, so one sender's messages can arrive slightly out of signing
    order; a sequence number is accepted once, if it is within `window` of the highest seen.
    """

    key: bytes
    fleet: str
    max_age_s: float = 30.0
    window: int = 1024
    last_seq: dict[str, int] = field(default_factory=dict)
    _seen: dict[str, set[int]] = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def verify(self, payload: bytes, now: float, *, senders: set[str] | None = None) -> dict:
        try:
            msg = json.loads(payload)
        except (ValueError, UnicodeDecodeError):
            raise Rejected("not JSON") from None
        if not isinstance(msg, dict) or not isinstance(msg.get("auth"), dict):
            raise Rejected("unauthenticated (no auth)")
        auth = dict(msg["auth"])
        mac = auth.pop("mac", None)
        if not isinstance(mac, str):
            raise Rejected("unauthenticated (no mac)")
        body = dict(msg, auth=auth)
        try:
            expected = hmac.new(self.key, canonical(body), hashlib.sha256).hexdigest()
        except (TypeError, ValueError):
            raise Rejected("unauthenticated (not canonical)") from None
        if not hmac.compare_digest(mac, expected):
            raise Rejected("bad mac (forged or another fleet's key)")
        if auth.get("fleet") != self.fleet:
            raise Rejected(f"other fleet '{auth.get('fleet')}'")
        sender, seq, t = auth.get("sender"), auth.get("seq"), auth.get("t")
        if not isinstance(sender, str) or not isinstance(seq, int) or not isinstance(t, (int, float)):
            raise Rejected("malformed auth")
        if senders is not None and sender not in senders:
            raise Rejected(f"sender '{sender}' not allowed here")
        if abs(float(t) - now) > self.max_age_s:
            raise Rejected(f"stale ({float(t) - now:+.1f} s)")
        with self._lock:
            top = self.last_seq.get(sender, 0)
            seen = self._seen.setdefault(sender, set())
            if seq <= top - self.window or seq in seen or seq <= 0:
                raise Rejected(f"replayed (seq {seq} from {sender})")
            seen.add(seq)
            if seq > top:
                self.last_seq[sender] = seq
                floor = seq - self.window
                if len(seen) > 2 * self.window:
                    seen.difference_update([s for s in seen if s <= floor])
        msg["auth"] = dict(auth, mac=mac)
        return msg
