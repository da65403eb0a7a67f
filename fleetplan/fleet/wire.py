"""What every fleet process does with a payload: decode, validate, authenticate, or count and drop.

A malformed or unknown message, or one that fails authentication, is never fatal: it is counted
(`Tally`) with its reason and key, and the receiver carries on.
"""

from __future__ import annotations

import json
import threading
from collections import Counter

from fleetplan.bus import messages
from fleetplan.bus.auth import Rejected, Verifier


def dumps(msg: dict) -> bytes:
    return json.dumps(msg, separators=(",", ":")).encode()


def payload_bytes(obj) -> bytes:
    """The bytes of a sample's or a query's payload (empty when there is none)."""
    p = getattr(obj, "payload", None)
    return b"" if p is None else p.to_bytes()


class Tally:
    """Rejected and malformed messages: counted by reason, the latest few kept for the log."""

    def __init__(self, keep: int = 50) -> None:
        self.rejected = 0
        self.malformed = 0
        self.reasons: Counter = Counter()
        self.recent: list[dict] = []
        self.keep = keep
        self._lock = threading.Lock()

    def add(self, kind: str, reason: str, key: str, t: float | None) -> None:
        with self._lock:
            if kind == "rejected":
                self.rejected += 1
            else:
                self.malformed += 1
            self.reasons[f"{kind}: {reason.split(' (')[0]}"] += 1
            self.recent.append({"t": t, "kind": kind, "reason": reason, "key": str(key)})
            del self.recent[:-self.keep]

    def as_dict(self) -> dict:
        with self._lock:
            return {"rejected": self.rejected, "malformed": self.malformed, "reasons": dict(self.reasons),
                    "recent": list(self.recent)}


def parse(payload: bytes, expect: str | None = None) -> dict:
    """A validated (unauthenticated) message, or `messages.BadMessage`."""
    try:
        msg = json.loads(payload)
    except (ValueError, UnicodeDecodeError):
        raise messages.BadMessage("not JSON") from None
    return messages.validate(msg, expect=expect)


def authenticated(verifier: Verifier, payload: bytes, now: float, *, senders: set[str],
                  expect: str) -> dict:
    """Verify then validate: `Rejected` (auth) or `messages.BadMessage` (shape)."""
    msg = verifier.verify(payload, now, senders=senders)
    return messages.validate(msg, expect=expect)


__all__ = ["Rejected", "Tally", "authenticated", "dumps", "parse", "payload_bytes"]
