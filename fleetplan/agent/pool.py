"""Agents stepped in a second process, in lockstep with the world: a dry run on two cores.

    pool = AgentPool(agents, remote=["auv1", "auv3"])   # forks; the child steps its copies
    pool.start_tick(now, taken, inbox, reports_due)    # hands the tick over, returns at once
    ...                                                 # the parent steps its own agents meanwhile
    out = pool.finish_tick()                            # {name: (commands, done, report)}
    agents = pool.close()                               # the child's agents back (logs, filter, helm)

Lockstep keeps a run exact: each remote agent sees what it would see in one process (the same
readings, messages and clock, in the same order), and its commands reach the world before the
world's next step, so the numbers do not depend on the machine's load or on where an agent ran.
The readings cross as plain columns (`sim_stub.world.World._take`), turned into rows in the
child; each tick costs one message each way.
"""

from __future__ import annotations

import multiprocessing as mp
import time
import traceback

from fleetplan.clock import SimClock

REPLY_TIMEOUT_S = 120.0     # one tick of four agents takes milliseconds; this means the child is stuck


class _RelayDriver:
    """A vehicle's drivers inside the child: readings handed over by the parent, commands kept
    for the parent to send on to the world."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.pending: list = []
        self.commands: list = []

    def read(self) -> list:
        out, self.pending = self.pending, []
        return out

    def command(self, actuators) -> None:
        self.commands.append(actuators)


def _serve(conn, agents: dict) -> None:
    from sim_stub.world import readings_from

    cpu0 = time.process_time()
    try:
        clock = SimClock(min(ag.clock.now() for ag in agents.values()))
        drivers = {}
        for name, ag in agents.items():
            drivers[name] = ag.driver = _RelayDriver(name)
            ag.clock = clock
        while True:
            msg = conn.recv()
            if msg[0] == "tick":
                _, now, taken, inbox, due = msg
                c0 = time.process_time()
                clock.advance_to(now)
                for name, readings in inbox.items():
                    for reading in readings:
                        agents[name].receive(reading)
                out = {}
                for name, ag in agents.items():
                    d = drivers[name]
                    d.pending = readings_from(taken.get(name, ()))
                    d.commands = []
                    ag.step()
                    out[name] = (d.commands, ag.done, ag.report() if name in due else None)
                conn.send(("ok", (out, time.process_time() - c0)))
            elif msg[0] == "close":
                for ag in agents.values():
                    ag.driver = ag.clock = None
                conn.send(("agents", (agents, time.process_time() - cpu0)))
                return
            else:
                raise ValueError(f"unknown request {msg[0]!r}")
    except Exception:   # the parent raises it: a child's failure must not pass as a hang
        try:
            conn.send(("error", traceback.format_exc()))
        except Exception:
            pass
    finally:
        conn.close()


def _context():
    methods = mp.get_all_start_methods()
    # fork: the child starts with the agents already built (no pickling, no re-import)
    return mp.get_context("fork" if "fork" in methods else "spawn")


class AgentPool:
    def __init__(self, agents: dict, remote: list[str]) -> None:
        self.remote = list(remote)
        ctx = _context()
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, {n: agents[n] for n in self.remote}),
                                 name="fleetplan-agents", daemon=True)
        self._proc.start()
        child.close()
        self._busy = False
        self.wait_s = 0.0           # the parent's time waiting for the child's reply
        self.tick_cpu_s = 0.0       # the child's CPU time stepping agents, summed over ticks
        self.last_tick_cpu_s = 0.0
        self.child_cpu_s = None     # the child's CPU time, known after close()

    def start_tick(self, now: float, taken: dict, inbox: dict, reports_due) -> None:
        """Hand over one tick: per remote agent its readings (World._take columns), the
        messages that reached it, and whether its report is due."""
        self._conn.send(("tick", now, taken, inbox, frozenset(reports_due)))
        self._busy = True

    def _reply(self):
        conn = self._conn
        waited = 0.0
        while not conn.poll(1.0):
            waited += 1.0
            if not self._proc.is_alive() or waited >= REPLY_TIMEOUT_S:
                raise RuntimeError("the dry run's agent process stopped answering "
                                   f"(exit code {self._proc.exitcode})")
        kind, payload = conn.recv()
        if kind == "error":
            raise RuntimeError("an agent failed in the dry run's agent process:\n" + payload)
        return payload

    def finish_tick(self) -> dict:
        """{name: (commands sent to its driver this tick, done, report or None)}."""
        self._busy = False
        t = time.perf_counter()
        out, self.last_tick_cpu_s = self._reply()
        self.wait_s += time.perf_counter() - t
        self.tick_cpu_s += self.last_tick_cpu_s
        return out

    def close(self) -> dict:
        """Stop the child; returns its agents (driver and clock unset: the caller reattaches)."""
        self._conn.send(("close",))
        agents, self.child_cpu_s = self._reply()
        self._proc.join(timeout=30)
        self._conn.close()
        return agents

    def terminate(self) -> None:
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=10)
        self._conn.close()
