"""Messages to and from vehicles: an acoustic modem under water, a radio at the surface.

A pure function of state: `send(msg_bytes, src, dst, t)` returns when the message arrives, or
None if it is lost. The modem is TDMA: each node owns one slot of `slot_s` per frame of
(nodes x slot_s); a message needs ceil(bytes / bytes_per_slot) slots, one per frame; then it
travels at the speed of sound. Each packet is lost with a probability rising with range (as
the signal-to-noise ratio falls); one lost packet loses the message. When both ends are at
the surface the radio carries it, fast and nearly always. The random draw is keyed by
(seed, src, dst, t, size), so the answer does not depend on who asked first.
"""

from __future__ import annotations

import math
import random
import zlib
from collections.abc import Callable, Sequence

import numpy as np

SURFACE_DEPTH_M = 0.5


class AcousticLink:
    def __init__(self, nodes: Sequence[str], position: Callable[[str, float], np.ndarray],
                 cfg: dict, seed: int, sound_speed_mps: float = 1482.0) -> None:
        """`position(name, t)` gives a node's true (north, east, depth) at time t."""
        self.nodes = list(nodes)
        self.position = position
        self.cfg = cfg
        self.seed = int(seed)
        self.c = float(sound_speed_mps)

    def _rng(self, src: str, dst: str, t: float, n: int) -> random.Random:
        # a small generator keyed by the message: cheap (the world asks thousands of times) and
        # independent of the order of calls
        return random.Random(zlib.crc32(f"{self.seed}:{src}>{dst}@{t:.6f}#{n}".encode()))

    def slot_start(self, src: str, t: float) -> float:
        """The start of `src`'s next TDMA slot at or after t."""
        k = self.nodes.index(src)
        slot = self.cfg["slot_s"]
        frame = slot * len(self.nodes)
        n = math.ceil((t - k * slot) / frame - 1e-12)
        return n * frame + k * slot

    def may_arrive_by(self, srcs, dsts, t: float, t_by: float) -> bool:
        """Whether a message sent at t by one of `srcs` could arrive at one of `dsts` (another
        node) by t_by, whatever its size and luck: the modem takes at least a slot, the radio
        (both ends at the surface at t) its latency. A bound: `send` may still say later or lost."""
        srcs = list(srcs)
        if not srcs:
            return False
        cfg, gap = self.cfg, t_by - t + 1e-9
        if cfg["slot_s"] <= gap:
            return True
        if cfg["radio_latency_s"] > gap:
            return False

        def up(n: str) -> bool:
            return self.position(n, t)[2] < SURFACE_DEPTH_M

        # the senders first: under way none of them is at the surface, and no receiver is looked up
        senders = [n for n in srcs if up(n)]
        return bool(senders) and any(up(d) and (d not in senders or len(senders) > 1) for d in dsts)

    def send(self, msg_bytes: int, src: str, dst: str, t: float) -> float | None:
        """Arrival time of a message sent at t, or None if it is lost."""
        return self.deliver(msg_bytes, src, dst, t, self.position(src, t), self.position(dst, t))

    def deliver(self, msg_bytes: int, src: str, dst: str, t: float, ps, pd) -> float | None:
        """`send` with the two ends' positions (north, east, depth) given."""
        cfg = self.cfg
        ps, pd = np.asarray(ps, float), np.asarray(pd, float)
        rng = self._rng(src, dst, t, msg_bytes)
        if ps[2] < SURFACE_DEPTH_M and pd[2] < SURFACE_DEPTH_M:
            return None if rng.random() < cfg["radio_loss"] else t + cfg["radio_latency_s"]
        r = float(np.linalg.norm(ps - pd))
        if r > cfg["max_range_m"]:
            return None
        packets = max(1, math.ceil(msg_bytes / cfg["bytes_per_slot"]))
        p_loss = min(1.0, cfg["base_loss"] + (cfg["loss_at_1km"] - cfg["base_loss"]) * (r / 1000.0) ** 2)
        if any(rng.random() < p_loss for _ in range(packets)):
            return None
        frame = cfg["slot_s"] * len(self.nodes)
        start = self.slot_start(src, t)
        return start + (packets - 1) * frame + cfg["slot_s"] + r / self.c
