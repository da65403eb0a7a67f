"""Fleet over Zenoh: mission delivery, nav latency, the Zenoh dry run's speed, 50 agents at 10 Hz.

    python tests/bench/bench_fleet.py [--quick]      # writes tests/bench/results/fleet.json

Targets (issue 8): missions delivered to and acknowledged by 7 agents within 200 ms; nav report
latency p99 under 5 ms on loopback; the Zenoh dry run of the bundled mission at least 50x
faster than real time; 50 agents reporting at 10 Hz for 60 s with no report lost.
All on 127.0.0.1, explicit endpoints, multicast scouting off; agents in client mode through a
Python session in router mode (as the dry run's simulator is).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.bus import keys, messages  # noqa: E402
from fleetplan.bus.session import open_session  # noqa: E402


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def bundled_plan(work: Path) -> Path:
    from fleetplan.commands.plan import plan_to_directory
    out = work / "plan"
    b = ROOT / "missions" / "bundled"
    plan_to_directory(b / "ship_track.csv", b / "survey.toml", out)
    return out


def bench_delivery(plan_dir: Path, work: Path, rounds: int = 8) -> dict:
    """7 `fleetplan agent` processes (client mode) through a Python router; the dispatcher here."""
    import subprocess

    from fleetplan.bus.auth import generate_key_file
    from fleetplan.fleet.dispatcher import Dispatcher
    from fleetplan.plan import read_plan

    plan = read_plan(plan_dir)
    key_file = work / "fleet.key"
    key = generate_key_file(key_file)
    ep = free_endpoint()
    router = open_session(mode="router", listen=[ep])
    procs = [subprocess.Popen([sys.executable, "-m", "fleetplan", "agent", "--name", v.name, "--fleet", "bench",
                               "--connect", ep, "--key", str(key_file), "--timeout", "120"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for v in plan.vehicles]
    d = Dispatcher(plan, "bench", key, connect=[ep], terminal=False)
    try:
        d.wait_alive(60.0)
        time.sleep(0.5)
        out, per = [], []
        for _ in range(rounds):
            d.acked, d.ack_ms = {}, {}
            t0 = time.perf_counter()
            d.deliver(timeout_s=20.0)
            out.append((time.perf_counter() - t0) * 1000.0)
            per.append(max(d.ack_ms.values()))
            time.sleep(0.3)
    finally:
        d.close()
        for p in procs:
            p.kill()
            p.wait(10)
        router.close()
    warm = out[1:]
    load = os.getloadavg()[0]
    transport = _delivery_transport(plan, d)
    sign = _sign_cost(d)
    return {"transport_only_ms": transport, "sign_ms": sign, "vehicles": len(plan.vehicles),
            "agent_processes": len(procs), "all_acked_ms": [round(x, 1) for x in out],
            "median_ms": round(float(np.median(out)), 1), "max_ms": round(float(max(out)), 1),
            "warm_median_ms": round(float(np.median(warm)), 1), "warm_max_ms": round(float(max(warm)), 1),
            "first_ms": round(out[0], 1), "target_ms": 200.0, "load_avg_1min": round(load, 2),
            "note": "signed mission (behaviour set + the vehicle's part of the plan, ~%d kB) to 7 agent "
                    "processes in parallel through a Python router, each verified, loaded into a helm and "
                    "acknowledged (a full load every round: nothing is cached aboard); median/max over all "
                    "rounds, the first (each process's first mission) included; warm_*: rounds 2.."
                    % (len(json.dumps(d.mission_message(plan.vehicles[0].name))) // 1024)}


def _sign_cost(d, rounds: int = 20) -> dict:
    """The dispatcher's signing of all seven missions, as `deliver` does it (bytes serialised once,
    one HMAC pass each) and as canonical JSON (the scheme before)."""
    from fleetplan.bus.auth import canonical

    def best(f):
        ts = []
        for _ in range(rounds):
            t0 = time.perf_counter()
            f()
            ts.append((time.perf_counter() - t0) * 1000.0)
        return round(float(np.median(ts)), 2)
    bodies = {n: d._mission_body(n) for n in d.names}
    msgs = {n: d.mission_message(n) for n in d.names}
    return {"bytes_hmac_all_ms": best(lambda: [d.signer.sign_body(b, t=0.0) for b in bodies.values()]),
            "canonical_json_once_each_ms": best(lambda: [canonical(dict(m, auth={"seq": 1})) for m in msgs.values()])}


def _delivery_transport(plan, d, rounds: int = 20) -> dict:
    """The same 7 signed missions, answered at once by bare queryables (no verification or
    loading): what the network path costs, router included."""
    ep = free_endpoint()
    router = open_session(mode="router", listen=[ep])
    server = open_session(mode="client", connect=[ep])
    client = open_session(mode="client", connect=[ep])
    qs = [server.declare_queryable(keys.vehicle("bare", v.name, "mission"),
                                   lambda q: q.reply(q.key_expr, b'{"ok":true}')) for v in plan.vehicles]
    bodies = {v.name: d.signer.sign(d.mission_message(v.name), t=0.0) for v in plan.vehicles}
    time.sleep(0.5)
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        hs = [client.get(keys.vehicle("bare", n, "mission"), payload=b, timeout=5.0) for n, b in bodies.items()]
        n_ok = sum(1 for h in hs for r in h if r.ok is not None)
        out.append((time.perf_counter() - t0) * 1000.0)
        assert n_ok == len(bodies)
    for q in qs:
        q.undeclare()
    for x in (client, server, router):
        x.close()
    return {"median_ms": round(float(np.median(out)), 2), "max_ms": round(float(max(out)), 2),
            "payload_kB": round(max(len(b) for b in bodies.values()) / 1024, 1)}


def bench_nav_latency(n: int = 2000) -> dict:
    """One agent's nav reports to the dispatcher through a router; latency by the send stamp."""
    ep = free_endpoint()
    router = open_session(mode="router", listen=[ep])
    a = open_session(mode="client", connect=[ep])
    b = open_session(mode="client", connect=[ep])
    lat = []
    done = threading.Event()

    def on_nav(sample):
        msg = json.loads(sample.payload.to_bytes())
        lat.append((time.perf_counter() - msg["t"]) * 1000.0)
        if len(lat) >= n:
            done.set()

    sub = b.declare_subscriber(keys.all_vehicles("bench", "nav"), on_nav)
    pub = a.declare_publisher(keys.vehicle("bench", "auv1", "nav"))
    time.sleep(0.5)
    for k in range(n):
        msg = messages.nav("auv1", time.perf_counter(), 1.0, 2.0, 10.0, 90.0, 1.5, "active")
        pub.put(json.dumps(msg).encode())
        time.sleep(0.002)
    done.wait(10.0)
    sub.undeclare()
    for s in (a, b, router):
        s.close()
    v = np.asarray(lat)
    return {"samples": int(len(v)), "sent": n, "p50_ms": round(float(np.percentile(v, 50)), 3),
            "p99_ms": round(float(np.percentile(v, 99)), 3), "max_ms": round(float(v.max()), 3),
            "target_p99_ms": 5.0, "path": "client -> Python router -> client, JSON nav/1, 500 Hz"}


def bench_fifty(n_agents: int = 50, rate_hz: float = 10.0, duration_s: float = 60.0, procs: int = 2) -> dict:
    """n agents (threads in `procs` processes) publishing nav at rate_hz; count what arrives."""
    import multiprocessing as mp

    ep = free_endpoint()
    router = open_session(mode="router", listen=[ep])
    got: dict[str, int] = {}
    seqs: dict[str, set] = {}
    lock = threading.Lock()
    sub_s = open_session(mode="client", connect=[ep])

    def on_nav(sample):
        msg = json.loads(sample.payload.to_bytes())
        with lock:
            seqs.setdefault(msg["name"], set()).add(msg["seq"])

    sub = sub_s.declare_subscriber(keys.all_vehicles("bench", "nav"), on_nav)
    time.sleep(0.5)
    names = [f"auv{i + 1}" for i in range(n_agents)]
    chunks = [names[i::procs] for i in range(procs)]
    start_at = time.time() + 2.0
    ctx = mp.get_context("spawn")
    ps = [ctx.Process(target=_publishers, args=(ep, c, rate_hz, duration_s, start_at)) for c in chunks]
    for p in ps:
        p.start()
    for p in ps:
        p.join(duration_s + 60)
    time.sleep(1.0)
    sub.undeclare()
    sub_s.close()
    router.close()
    expected = int(round(rate_hz * duration_s))
    lost = {n: expected - len(seqs.get(n, ())) for n in names}
    return {"agents": n_agents, "rate_hz": rate_hz, "duration_s": duration_s, "processes": procs,
            "expected_per_agent": expected, "received": int(sum(len(v) for v in seqs.values())),
            "lost_total": int(sum(lost.values())), "agents_with_loss": sorted(k for k, v in lost.items() if v)}


def _publishers(ep, names, rate_hz, duration_s, start_at):
    s = open_session(mode="client", connect=[ep])
    pubs = {n: s.declare_publisher(keys.vehicle("bench", n, "nav")) for n in names}
    time.sleep(max(0.0, start_at - time.time()))
    period = 1.0 / rate_hz
    t0 = time.monotonic()
    for k in range(int(round(rate_hz * duration_s))):
        for n, p in pubs.items():
            msg = messages.nav(n, k * period, 1.0, 2.0, 10.0, 90.0, 1.5, "active", seq=k)
            p.put(json.dumps(msg).encode())
        time.sleep(max(0.0, t0 + (k + 1) * period - time.monotonic()))
    time.sleep(1.0)
    s.close()


def bench_dryrun(plan_dir: Path, work: Path) -> dict:
    from fleetplan.dryrun import dry_run
    from fleetplan.fleet.zenoh_dryrun import zenoh_dry_run
    from fleetplan.plan import read_plan
    from fleetplan.run_summary import summarise

    z = zenoh_dry_run(plan_dir, work / "zenoh_run", picture=False)
    t0 = time.perf_counter()
    r = dry_run(read_plan(plan_dir), seed=0)
    wall = time.perf_counter() - t0
    s = summarise(r)
    return {"zenoh": {"coverage": z["coverage"], "sim_s": z["sim_s"], "wall_s": z["wall_s"],
                      "x_real_time": z["x_real_time"], "missions_complete": z["missions_complete"],
                      "profile_s": z.get("profile_s")},
            "in_process": {"coverage": s["coverage"], "sim_s": s["sim_s"], "wall_s": round(wall, 2),
                           "x_real_time": round(s["sim_s"] / wall, 1), "missions_complete": s["missions_complete"]},
            "target_x_real_time": 50.0, "cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0]}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the dry run; 50 agents for 10 s")
    ap.add_argument("--only", choices=("delivery", "latency", "fifty", "dryrun"))
    args = ap.parse_args()
    out_path = ROOT / "tests" / "bench" / "results" / "fleet.json"
    results = json.loads(out_path.read_text()) if out_path.exists() and args.only else {}
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        plan_dir = bundled_plan(work)
        todo = [args.only] if args.only else ["delivery", "latency", "fifty"] + ([] if args.quick else ["dryrun"])
        for name in todo:
            t = time.perf_counter()
            if name == "delivery":
                results["delivery"] = bench_delivery(plan_dir, work)
            elif name == "latency":
                results["nav_latency"] = bench_nav_latency()
            elif name == "fifty":
                results["fifty_agents"] = bench_fifty(duration_s=10.0 if args.quick else 60.0)
            else:
                results["dryrun"] = bench_dryrun(plan_dir, work)
            print(f"[{name}] {time.perf_counter() - t:.1f} s", file=sys.stderr)
    results["load_avg_1min"] = os.getloadavg()[0]
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(results, indent=1) + "\n")
    print(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
