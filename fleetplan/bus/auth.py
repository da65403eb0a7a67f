"""Authenticated messages: HMAC-SHA256 with a per-fleet key, a timestamp and a sequence number.

A signed payload is the message's own JSON object with an `auth` member
`{"fleet", "sender", "seq", "t", "mac"}`, written last, `mac` last in it:

    {...the message's fields...,"auth":{"fleet":"alpha","sender":"dispatcher","seq":7,"t":12.5,"mac":"<64 hex>"}}

The MAC (HMAC-SHA256) covers the payload's exact bytes up to and including `"mac":"`, i.e.
every byte but the MAC itself and the closing `"}}`, so a reader without the key still sees
every field (an operator's console), and a receiver rejects forged, stale, replayed or
other-fleet messages. MACing the bytes as sent (as JWS does) rather than a canonical
re-serialisation costs one HMAC pass: the bundled mission's seven 136 kB missions sign in 1 ms
(measured: tests/bench/bench_fleet.py) where one canonical serialisation of each took 60 ms and
signing took two; and a body can be serialised once and signed afresh on each delivery
(`Signer.sign_body`)."""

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


_MAC_KEY = b',"mac":"'
_MAC_END = b'"}}'
_MAC_HEX = 64
_TAIL = _MAC_HEX + len(_MAC_END)


def canonical(obj: dict) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False).encode()


def body_bytes(message: dict) -> bytes:
    """A message's JSON as `Signer.sign_body` signs it (its `auth`, if any, left out)."""
    body = {k: v for k, v in message.items() if k != "auth"}
    return json.dumps(body, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()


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
        return self.sign_body(body_bytes(message), t)

    def sign_body(self, body: bytes, t: float) -> bytes:
        """Sign a message already serialised (`body_bytes`): a JSON object without `auth`."""
        body = bytes(body).rstrip()
        if not (body.startswith(b"{") and body.endswith(b"}")):
            raise ValueError("a signed message must be a JSON object")
        self.seq += 1
        auth = json.dumps({"fleet": self.fleet, "sender": self.sender, "seq": self.seq, "t": float(t)},
                          separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()
        head = body[:-1] + (b"," if body[1:-1].strip() else b"") + b'"auth":' + auth[:-1] + _MAC_KEY
        return head + hmac.new(self.key, head, hashlib.sha256).hexdigest().encode() + _MAC_END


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
        payload = bytes(payload)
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
        head = payload[:-_TAIL]
        if not (head.endswith(_MAC_KEY) and payload.endswith(_MAC_END)
                and payload[-_TAIL:-len(_MAC_END)] == mac.encode("ascii", "replace")):
            raise Rejected("unauthenticated (mac not where the signer puts it)")
        expected = hmac.new(self.key, head, hashlib.sha256).hexdigest()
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
