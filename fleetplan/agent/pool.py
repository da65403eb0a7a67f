"""Agents stepped in a second process, in lockstep with the world: a dry run on two cores.

    pool = AgentPool(agents, remote=["auv4", "auv5"])   # forks; the child steps its copies
    pool.start_tick(now, taken, inbox, due)            # hands the tick over, returns at once
    ...                                                 # the parent steps its own agents meanwhile
    out = pool.finish_tick()                            # [(commands, done, report)] in `remote` order
    agents = pool.close()                               # the child's agents back (logs, filter, helm)

Up to two ticks may be in hand at once: the next tick can be handed over before the last one's
answer is taken (`fleetplan.dryrun` hands tick k+1 over as soon as the world has stepped to it,
while the child is still on tick k). A tick handed over with `more=True` waits in the child for
`add_inbox` (messages that can only be known once the previous tick's answer is in) before its
agents step.

Lockstep keeps a run exact: each remote agent sees what it would see in one process (the same
readings, messages and clock, in the same order), and its commands reach the world before the
world's next step, so the numbers do not depend on the machine's load or on where an agent ran.
The readings cross as plain columns (`sim_stub.world.World._take`); the child hands them to its
agents the way the world's own driver would (columns if it offers `take`, rows otherwise).

A tick is a millisecond or two, so the hand-over is kept small: one pickle (protocol 5) each way
of plain lists and tuples (agents by position, commands as (rpm, rudder, elevator)), through a
shared buffer, with a semaphore as the wake-up (a futex: no socket, no select; a socket's
synchronous wake-up also pulls the woken process onto the waker's core, where it preempts the
process that should be stepping its own agents meanwhile). The pipe stays for what is rare or
large: the agents coming back at the end, a child's traceback, an oversized tick.
"""

from __future__ import annotations

import mmap
import multiprocessing as mp
import os
import pickle
import time
import traceback

from fleetplan.clock import SimClock
from fleetplan.vehicle_io import Actuators, readings_from

REPLY_TIMEOUT_S = 120.0     # one tick of four agents takes milliseconds; this means the child is stuck
PROTOCOL = 5
BUFFER_BYTES = 1 << 22      # a tick's hand-over is a few kB; larger ones go through the pipe
_VIA_PIPE = 0               # the length word of a buffer whose message is on the pipe instead
SPIN_S = 0.003              # how long a side polls for the other's message before it sleeps


def _acquire(sem, spin_s: float, timeout_s: float) -> bool:
    """Take the semaphore, polling it for up to `spin_s` before sleeping on it: a tick's wait for
    the other process is a fraction of a millisecond, and a sleeper's wake-up costs more (the
    scheduler often runs it on the waker's core, which then loses its turn, on cold caches)."""
    if sem.acquire(False):
        return True
    clock = time.perf_counter
    end = clock() + spin_s
    while clock() < end:
        if sem.acquire(False):
            return True
    return sem.acquire(timeout=timeout_s)


class _RelayDriver:
    """A vehicle's drivers inside the child: readings handed over by the parent, commands kept
    for the parent to send on to the world."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.pending: list = []     # World._take columns
        self.commands: list = []

    def read(self) -> list:
        out, self.pending = self.pending, []
        return readings_from(out)

    def command(self, actuators) -> None:
        self.commands.append((actuators.rpm, actuators.rudder_rad, actuators.elevator_rad))


class _ColumnRelayDriver(_RelayDriver):
    """The relay of a world whose driver hands its readings over as columns (`take`)."""

    def take(self) -> list:
        out, self.pending = self.pending, []
        return out


class _Channel:
    """Two shared buffers each way, used in turn, and a semaphore per direction: a message is its
    length word and its pickle; length `_VIA_PIPE` says it went through the pipe. Two, because
    a side may write its next message before the other has read the last (one tick handed over
    ahead, `AgentPool`); never a third, so the buffer written is always one already read."""

    def __init__(self, ctx) -> None:
        self.to_child, self.to_parent = ctx.Semaphore(0), ctx.Semaphore(0)
        # anonymous: shared with the forked child
        self.down = (mmap.mmap(-1, BUFFER_BYTES), mmap.mmap(-1, BUFFER_BYTES))
        self.up = (mmap.mmap(-1, BUFFER_BYTES), mmap.mmap(-1, BUFFER_BYTES))

    @staticmethod
    def put(buf: mmap.mmap, data: bytes) -> bool:
        n = len(data)
        if n + 8 > len(buf):
            buf[:8] = _VIA_PIPE.to_bytes(8, "little")
            return False
        buf[8:8 + n] = data
        buf[:8] = n.to_bytes(8, "little")
        return True

    @staticmethod
    def get(buf: mmap.mmap):
        n = int.from_bytes(buf[:8], "little")
        return None if n == _VIA_PIPE else buf[8:8 + n]

    def close(self) -> None:
        for buf in self.down + self.up:
            buf.close()


def _serve(conn, agents: dict, chan: _Channel | None) -> None:
    cpu0 = time.process_time()
    perf, cpu = time.perf_counter, time.process_time
    loads, dumps = pickle.loads, pickle.dumps
    parent = os.getppid()
    idle_s = 0.0
    seq = {"in": 0, "out": 0}       # messages read and written: which buffer is next

    def reply(msg) -> None:
        data = dumps(msg, PROTOCOL)
        on_pipe = chan is None or not chan.put(chan.up[seq["out"] & 1], data)
        seq["out"] += 1
        if chan is not None:
            chan.to_parent.release()
        if on_pipe:     # after the release: the parent reads it while it is being written
            conn.send_bytes(data)

    def arrived() -> bool:
        return _acquire(chan.to_child, SPIN_S, 1.0) if chan is not None else conn.poll(1.0)

    try:
        clock = SimClock(min(ag.clock.now() for ag in agents.values()))
        order = []
        for name, ag in agents.items():
            relay = _ColumnRelayDriver if hasattr(ag.driver, "take") else _RelayDriver
            d = ag.driver = relay(name)
            ag.clock = clock
            order.append((ag, d))
        while True:
            w = perf()
            while not arrived():
                if os.getppid() != parent:
                    return          # the parent is gone: nobody to answer
            c0 = cpu()
            idle_s += perf() - w
            data = chan.get(chan.down[seq["in"] & 1]) if chan is not None else None
            seq["in"] += 1
            msg = loads(data if data is not None else conn.recv_bytes())
            if msg is None:
                for ag in agents.values():
                    ag.driver = ag.clock = None
                reply(("agents", (agents, cpu() - cpu0, idle_s)))
                return
            now, taken, inbox, due, more = msg
            if more:        # `add_inbox`: always by the pipe, after the tick it completes
                w = perf()
                later = loads(conn.recv_bytes())
                idle_s += perf() - w
                inbox = list(inbox or []) + list(later or [])
            clock.advance_to(now)
            if inbox:
                for k, readings in inbox:
                    receive = order[k][0].receive
                    for reading in readings:
                        receive(reading)
            out = []
            for k, (ag, d) in enumerate(order):
                d.pending = taken[k]
                d.commands = []
                ag.step()
                out.append((d.commands, ag.done, ag.report() if k in due else None))
            reply(("ok", out, cpu() - c0))
    except Exception:   # the parent raises it: a child's failure must not pass as a hang
        try:
            reply(("error", traceback.format_exc()))
        except Exception:
            pass
    finally:
        conn.close()


def _context():
    methods = mp.get_all_start_methods()
    # fork: the child starts with the agents already built (no pickling, no re-import), and
    # shares the anonymous buffers
    return mp.get_context("fork" if "fork" in methods else "spawn")


class AgentPool:
    def __init__(self, agents: dict, remote: list[str]) -> None:
        self.remote = list(remote)
        ctx = _context()
        self._conn, child = ctx.Pipe()
        # the shared buffers reach the child only through fork; spawned, all goes by the pipe
        self._chan = _Channel(ctx) if ctx.get_start_method() == "fork" else None
        self._proc = ctx.Process(target=_serve, args=(child, {n: agents[n] for n in self.remote}, self._chan),
                                 name="fleetplan-agents", daemon=True)
        self._proc.start()
        child.close()
        self.ticks = 0
        self.bytes_sent = 0
        self.send_s = 0.0           # the parent's time handing ticks over (pickling, writing, waking)
        self.wait_s = 0.0           # the parent's time waiting for the child's reply
        self.recv_s = 0.0           # the parent's time reading and unpickling replies
        self.tick_cpu_s = 0.0       # the child's CPU time per tick (unpickling, stepping, pickling)
        self.last_tick_cpu_s = 0.0
        self.child_cpu_s = None     # the child's CPU time, known after close()
        self.child_idle_s = None    # the child's time waiting for the parent, known after close()
        self._sent = self._read = 0     # messages written and answers read: which buffer is next
        self._in_hand = 0               # ticks handed over and not yet answered
        self._wants_more = False        # the last tick handed over waits for `add_inbox`

    def _send(self, msg) -> None:
        data = pickle.dumps(msg, PROTOCOL)
        self.bytes_sent += len(data)
        chan = self._chan
        on_pipe = chan is None or not chan.put(chan.down[self._sent & 1], data)
        self._sent += 1
        if chan is not None:
            chan.to_child.release()
        if on_pipe:
            self._conn.send_bytes(data)

    def start_tick(self, now: float, taken: list, inbox: list | None, due: set, more: bool = False) -> None:
        """Hand over one tick: per remote agent (in `remote` order) its readings (World._take
        columns); the messages that reached them, [(position in `remote`, [readings])] or None;
        the positions whose report is due. `more`: the child waits for `add_inbox` before
        stepping it. At most two ticks in hand (the last one's answer not yet taken)."""
        if self._in_hand >= 2:
            raise RuntimeError("AgentPool: a third tick handed over before the first was answered")
        if self._wants_more:
            raise RuntimeError("AgentPool: the last tick still waits for add_inbox")
        t = time.perf_counter()
        self._send((now, taken, inbox, due, bool(more)))
        self._in_hand += 1
        self._wants_more = bool(more)
        self.send_s += time.perf_counter() - t

    def add_inbox(self, inbox: list | None) -> None:
        """The rest of the last tick's messages (as `start_tick`'s `inbox`), for a tick handed
        over with `more=True`: the child delivers them after the first ones, then steps."""
        if not self._wants_more:
            raise RuntimeError("AgentPool: add_inbox without a tick that waits for it")
        self._wants_more = False
        self._conn.send_bytes(pickle.dumps(inbox or None, PROTOCOL))

    def _reply(self):
        waited = 0.0
        chan = self._chan
        while not (_acquire(chan.to_parent, SPIN_S, 1.0) if chan is not None else self._conn.poll(1.0)):
            waited += 1.0
            if not self._proc.is_alive() or waited >= REPLY_TIMEOUT_S:
                raise RuntimeError("the dry run's agent process stopped answering "
                                   f"(exit code {self._proc.exitcode})")
        t = time.perf_counter()
        data = chan.get(chan.up[self._read & 1]) if chan is not None else None
        self._read += 1
        msg = pickle.loads(data if data is not None else self._conn.recv_bytes())
        self.recv_s += time.perf_counter() - t
        if msg[0] == "error":
            raise RuntimeError("an agent failed in the dry run's agent process:\n" + msg[1])
        return msg

    def finish_tick(self) -> list:
        """[(commands sent to its driver this tick, as Actuators; done; report or None)] per
        remote agent, in `remote` order."""
        if not self._in_hand:
            raise RuntimeError("AgentPool: finish_tick without a tick in hand")
        t = time.perf_counter()
        _, out, self.last_tick_cpu_s = self._reply()
        self._in_hand -= 1
        self.wait_s += time.perf_counter() - t
        self.tick_cpu_s += self.last_tick_cpu_s
        self.ticks += 1
        return [([Actuators(*c) for c in cmds], done, rep) for cmds, done, rep in out]

    def stats(self) -> dict:
        """Where the hand-over's time goes (seconds, summed over ticks; wait_s includes the
        child's own stepping, child_idle_s is the child waiting for the parent)."""
        out = {"ticks": self.ticks, "bytes_sent": self.bytes_sent, "send_s": self.send_s,
               "wait_s": self.wait_s, "recv_s": self.recv_s, "tick_cpu_s": self.tick_cpu_s}
        if self.child_cpu_s is not None:
            out.update(cpu_s=self.child_cpu_s, child_idle_s=self.child_idle_s)
        return {k: round(v, 3) if isinstance(v, float) else v for k, v in out.items()}

    def close(self) -> dict:
        """Stop the child; returns its agents (driver and clock unset: the caller reattaches).
        Every tick handed over must have been answered (`finish_tick`) first."""
        if self._in_hand or self._wants_more:
            raise RuntimeError("AgentPool: closed with a tick still in hand")
        self._send(None)
        _, (agents, self.child_cpu_s, self.child_idle_s) = self._reply()
        self._proc.join(timeout=30)
        self._conn.close()
        if self._chan is not None:
            self._chan.close()
        return agents

    def terminate(self) -> None:
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=10)
        self._conn.close()
