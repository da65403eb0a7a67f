"""Dry-run benchmark (issue 6 targets), printed beside the paper's figures.

    python tests/bench/bench_dryrun.py [--seeds N] [--quick]

1. The paper's Bayview navigation course (missions/bayview, one vehicle, three laps, four
   fixed transponders) flown closed loop by the agent, ranges every 30 s and every 2 s:
   on-board nav mean horizontal error (target <= 1.0 m / <= 0.5 m; paper 1.84 m at 30 s) and
   the true track's mean distance from the waypoint path (paper 1.95 m).
2. The bundled 7-vehicle mission (missions/bundled, planned with `fleetplan plan`): coverage
   (target >= 95 %), cross-track on measure legs (mean <= 0.5 m, 95 % within 1 m), depth within
   +-1 m on measure legs, nav error (ranges every 2 s, and every 30 s).
3. Speed of the bundled dry run (target >= 200x real time on 2 cores), seed 0, in one run:
   one process (the default) and the agents in two (`workers=2`, `fleetplan.agent.pool`), each as
   simulated seconds per wall second, per CPU second (both processes' CPU) and per
   critical-path CPU second (each tick counted as the longer of the parent's round and the
   child's tick, in CPU: about the wall time on two otherwise idle cores, less sensitive to
   the machine's load); `--baseline REV` adds the code of git revision REV (e.g. the commit before
   a change) measured in the same run, for a ratio; `--repeat N` flies one and two processes
   alternately N times each and keeps medians and every run with its load (the hand-over's
   own timings beside each two-process run); and the whole `fleetplan dryrun` command
   end to end (imports, mission generation, the flight, writing the run and its picture).
   The machine is shared: compare ratios from one run, not absolute seconds across runs.
Median and worst over seeds. Writes tests/bench/results/dryrun.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fleetplan.dryrun import default_workers, dry_run, fly_course  # noqa: E402
from fleetplan.nav.course import load_course  # noqa: E402
from fleetplan.plan import read_plan  # noqa: E402
from fleetplan.run_summary import summarise  # noqa: E402

PAPER = {"onboard_nav_mean_m_30s": 1.84, "post_nav_mean_m_2s": 0.74, "track_from_path_mean_m": 1.95,
         "controller_track_from_path_mean_m": 1.51}
TARGETS = {"nav_30s_m": 1.0, "nav_2s_m": 0.5, "cross_track_mean_m": 0.5, "cross_track_within_1m": 0.95,
           "depth_m": 1.0, "coverage": 0.95, "x_real_time": 200.0}


def agg(values, higher_is_better: bool = False) -> dict:
    """Median, worst and best over seeds (worst: the largest error, or the smallest share)."""
    v = np.asarray([x for x in values if x is not None], float)
    if not len(v):
        return {"median": None, "worst": None, "per_seed": []}
    lo, hi = round(float(v.min()), 4), round(float(v.max()), 4)
    return {"median": round(float(np.median(v)), 4), "worst": lo if higher_is_better else hi,
            "best": hi if higher_is_better else lo, "per_seed": [round(float(x), 4) for x in v]}


def bayview(seeds: int, laps: int) -> dict:
    course = load_course(ROOT / "missions" / "bayview" / "course.toml")
    out = {}
    for interval in course.range_intervals_s:
        nav, cross, rt = [], [], []
        for seed in range(seeds):
            c0 = time.process_time()
            r = fly_course(course, interval_s=interval, seed=seed, laps=laps)
            cpu = time.process_time() - c0
            s = summarise(r)
            v = s["vehicles"]["auv1"]
            nav.append(v["nav_error_m"]["mean"])
            cross.append(v["cross_track_m"]["mean"])
            rt.append(r.sim_s / max(cpu, 1e-9))
        target = TARGETS["nav_30s_m"] if interval >= 10 else TARGETS["nav_2s_m"]
        out[f"ranges_every_{interval:g}s"] = {
            "onboard_nav_mean_error_m": agg(nav), "target_m": target,
            "paper_m": PAPER["onboard_nav_mean_m_30s"] if interval >= 10 else None,
            "true_track_from_path_mean_m": agg(cross), "paper_track_from_path_m": PAPER["track_from_path_mean_m"],
            "x_real_time_cpu": round(float(np.median(rt)), 1),
            "met": bool(max(nav) <= target)}
    return out


def bundled_plan(workdir: Path) -> Path:
    plan_dir = workdir / "plan"
    if not (plan_dir / "plan.json").exists():
        subprocess.run([sys.executable, "-m", "fleetplan", "plan", str(ROOT / "missions/bundled/ship_track.csv"),
                        "--survey", str(ROOT / "missions/bundled/survey.toml"), "--out", str(plan_dir)],
                       check=True, capture_output=True, timeout=600)
    return plan_dir


def bundled(seeds: int, workdir: Path, intervals=(2.0, 30.0)) -> dict:
    from sim_stub.config import load_sim_config
    plan = read_plan(bundled_plan(workdir))
    out = {}
    for interval in intervals:
        rows = []
        for seed in range(seeds if interval == intervals[0] else max(1, seeds // 2)):
            cfg = load_sim_config(None, {"ranging": {"interval_s": interval}})
            c0 = time.process_time()
            r = dry_run(plan, seed=seed, sim_config=cfg)
            cpu = time.process_time() - c0 + (r.profile.get("worker") or {}).get("cpu_s", 0.0)
            s = summarise(r)
            rows.append({"coverage": s["coverage"], "nav": s["nav_error_m"]["mean"],
                         "nav_p95": s["nav_error_m"]["p95"], "cross": s["cross_track_m"]["mean"],
                         "cross_p95": s["cross_track_m"]["p95"], "within_1m": s["cross_track_within_1m"],
                         "depth_max": s["depth_error_m"]["max"], "x_wall": s["x_real_time"],
                         "x_cpu": r.sim_s / max(cpu, 1e-9), "complete": s["missions_complete"],
                         "x_crit": r.sim_s / max((r.profile.get("worker") or {}).get("critical_path_cpu_s", cpu), 1e-9),
                         "profile": s["profile_s"], "sim_s": s["sim_s"], "wall_s": s["wall_s"], "cpu_s": cpu})
        col = lambda k: [row[k] for row in rows]   # noqa: E731
        out[f"ranges_every_{interval:g}s"] = {
            "coverage": agg(col("coverage"), True), "nav_error_mean_m": agg(col("nav")),
            "nav_error_p95_m": agg(col("nav_p95")), "cross_track_mean_m": agg(col("cross")),
            "cross_track_p95_m": agg(col("cross_p95")), "cross_track_within_1m": agg(col("within_1m"), True),
            "depth_error_max_m": agg(col("depth_max")), "x_real_time_wall": agg(col("x_wall")),
            "x_real_time_cpu": agg(col("x_cpu")), "x_real_time_critical_path": agg(col("x_crit")),
            "missions_complete": col("complete"),
            "sim_s": col("sim_s"), "wall_s": col("wall_s"), "cpu_s": col("cpu_s"), "profile_s": col("profile")}
    return out


def _x(sim_s: float, seconds: float | None) -> float | None:
    return round(sim_s / seconds, 1) if seconds else None


def _speed_row(r, cpu: float) -> dict:
    crit = (r.profile.get("worker") or {}).get("critical_path_cpu_s")
    return {"sim_s": round(r.sim_s, 1), "wall_s": round(r.wall_s, 3), "cpu_s": round(cpu, 3),
            "critical_path_cpu_s": crit if crit is not None else round(cpu, 3),
            "x_wall": _x(r.sim_s, r.wall_s), "x_cpu": _x(r.sim_s, cpu),
            "x_critical_path": _x(r.sim_s, crit if crit is not None else cpu),
            "agent_workers": r.profile.get("agent_workers", 1)}


BASELINE_DRIVER = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from fleetplan.plan import read_plan
from fleetplan.dryrun import dry_run
plan = read_plan(sys.argv[2])
c0, w0 = time.process_time(), time.perf_counter()
r = dry_run(plan, seed=0)
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
print(json.dumps({"sim_s": r.sim_s, "cpu_s": cpu, "wall_s": wall}))
"""


def baseline(rev: str, plan_dir: Path, workdir: Path) -> dict:
    """The dry run of git revision `rev` (its behaviors, sim_stub, fleetplan), in a subprocess."""
    src = workdir / f"baseline-{rev}"
    if not (src / "fleetplan").exists():
        src.mkdir(parents=True, exist_ok=True)
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "behaviors", "sim_stub", "fleetplan", "missions"],
                              check=True, capture_output=True, timeout=120).stdout
        subprocess.run(["tar", "-x", "-C", str(src)], input=arch, check=True, timeout=120)
    out = subprocess.run([sys.executable, "-c", BASELINE_DRIVER, str(src), str(plan_dir)], check=True,
                         capture_output=True, text=True, timeout=1800, cwd=str(workdir))
    row = json.loads(out.stdout.strip().splitlines()[-1])
    return {"rev": rev, "sim_s": round(row["sim_s"], 1), "wall_s": round(row["wall_s"], 3),
            "cpu_s": round(row["cpu_s"], 3), "x_wall": _x(row["sim_s"], row["wall_s"]),
            "x_cpu": _x(row["sim_s"], row["cpu_s"])}


def end_to_end(plan_dir: Path, workdir: Path) -> dict:
    """`fleetplan dryrun PLAN --out RUN` as a user runs it: wall and CPU of the whole command."""
    import resource

    run_dir = workdir / "e2e-run"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fleetplan", "dryrun", str(plan_dir), "--out", str(run_dir)],
                   check=True, capture_output=True, timeout=1800, cwd=str(ROOT))
    wall = time.perf_counter() - w0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    s = json.loads((run_dir / "summary.json").read_text())
    return {"command": "python -m fleetplan dryrun PLAN --out RUN", "sim_s": s["sim_s"],
            "wall_s": round(wall, 3), "cpu_s": round(cpu, 3), "x_wall": _x(s["sim_s"], wall),
            "x_cpu": _x(s["sim_s"], cpu), "flight_x_wall": s.get("x_real_time")}


def _median_row(rows: list[dict]) -> dict:
    """The run of median wall speed, with the medians of the other speeds beside it."""
    rows = sorted(rows, key=lambda r: r["x_wall"] or 0.0)
    out = dict(rows[len(rows) // 2])
    for k in ("x_wall", "x_cpu", "x_critical_path"):
        out[k + "_median"] = round(float(np.median([r[k] or 0.0 for r in rows])), 1)
        out[k] = out[k + "_median"]
    out["runs"] = len(rows)
    return out


def speed(workdir: Path, baseline_rev: str | None, e2e: bool, repeat: int = 1) -> dict:
    """One process and two, alternately (the order swapped each round), `repeat` times each:
    on a shared machine the load changes from minute to minute, so only pairs run in the
    same minutes compare; the medians and every run (with the load when it began) are kept."""
    from sim_stub.config import load_sim_config
    plan_dir = bundled_plan(workdir)
    plan = read_plan(plan_dir)
    out = {"load_average_1min": os.getloadavg()[0]}
    out["default_workers"] = default_workers(len(plan.vehicles))
    runs: dict = {"two_processes": [], "one_process": []}
    pairs = (("two_processes", 2), ("one_process", 1))
    for k in range(repeat):
        for label, workers in (pairs if k % 2 == 0 else pairs[::-1]):
            cfg = load_sim_config(None, {"ranging": {"interval_s": 2.0}})
            load = os.getloadavg()[0]
            c0 = time.process_time()
            r = dry_run(plan, seed=0, sim_config=cfg, workers=workers)
            cpu = time.process_time() - c0 + (r.profile.get("worker") or {}).get("cpu_s", 0.0)
            row = {**_speed_row(r, cpu), "round": k, "load_average_1min": round(load, 2)}
            if r.profile.get("worker"):
                row["hand_over"] = r.profile["worker"]
            runs[label].append(row)
            print(f"speed, round {k}, {label}: {row['x_wall']}x wall, {row['x_cpu']}x CPU, "
                  f"{row['x_critical_path']}x critical path (load {load:.1f})", flush=True)
    for label, rows in runs.items():
        out[label] = _median_row(rows) if repeat > 1 else rows[0]
    out["runs"] = runs
    out["speedup_of_two_wall_per_round"] = [
        round(b["wall_s"] / a["wall_s"], 3) for a, b in zip(runs["two_processes"], runs["one_process"])]
    if baseline_rev:
        out["baseline"] = b = baseline(baseline_rev, plan_dir, workdir)
        out["ratio_vs_baseline"] = {
            "cpu_one_process": round(b["cpu_s"] / out["one_process"]["cpu_s"], 2),
            "critical_path_two_processes": round(b["cpu_s"] / out["two_processes"]["critical_path_cpu_s"], 2),
            "wall_one_process": round(b["wall_s"] / out["one_process"]["wall_s"], 2),
            "wall_two_processes": round(b["wall_s"] / out["two_processes"]["wall_s"], 2)}
    if e2e:
        out["end_to_end"] = end_to_end(plan_dir, workdir)
    out["load_average_1min_after"] = os.getloadavg()[0]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--laps", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="one seed, bundled at 2 s ranging only")
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--baseline", metavar="REV", default=None,
                    help="also time the dry run of this git revision, in the same run (a ratio)")
    ap.add_argument("--no-e2e", action="store_true", help="skip the end-to-end `fleetplan dryrun` timing")
    ap.add_argument("--speed-only", action="store_true", help="only the speed section")
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="speed: fly one process and two alternately N times each (medians)")
    args = ap.parse_args(argv)
    seeds = 1 if args.quick else args.seeds
    work = args.workdir or Path(tempfile.mkdtemp(prefix="bench_dryrun."))
    res = {"benchmark": "dryrun", "cpu_count": os.cpu_count(), "load_average_1min_at_start": os.getloadavg()[0],
           "paper": PAPER, "targets": TARGETS, "seeds": seeds}
    res["speed"] = sp = speed(work, args.baseline, not args.no_e2e, args.repeat)
    print(f"speed, default: {sp['default_workers']} process(es) on this machine now")
    for label in ("two_processes", "one_process", "baseline", "end_to_end"):
        if label in sp:
            v = sp[label]
            print(f"speed, {label}: {v['x_wall']}x real time per wall second, {v['x_cpu']}x per CPU second"
                  + (f", {v['x_critical_path']}x per critical-path CPU second (two idle cores)"
                     if "x_critical_path" in v else ""))
    print("speed, one-process wall over two-process wall, per round (> 1: two faster):",
          sp["speedup_of_two_wall_per_round"])
    if "ratio_vs_baseline" in sp:
        print("speed, ratio vs baseline:", sp["ratio_vs_baseline"])
    print(f"speed, load average {sp['load_average_1min']:.1f} before, {sp['load_average_1min_after']:.1f} after "
          f"({os.cpu_count()} cores)")
    if args.speed_only:
        _write(res, keep_other_sections=True)
        return 0
    res["bayview"] = bayview(seeds, args.laps)
    for k, v in res["bayview"].items():
        print(f"Bayview, {k}: on-board nav mean error median {v['onboard_nav_mean_error_m']['median']} m, "
              f"worst {v['onboard_nav_mean_error_m']['worst']} m (target {v['target_m']} m; paper {v['paper_m']}); "
              f"true track from path mean {v['true_track_from_path_mean_m']['median']} m (paper 1.95 m)")
    res["bundled"] = bundled(seeds, work, (2.0,) if args.quick else (2.0, 30.0))
    for k, v in res["bundled"].items():
        print(f"bundled, {k}: coverage median {v['coverage']['median']} (worst {v['coverage']['worst']}); "
              f"nav mean {v['nav_error_mean_m']['median']} m (worst {v['nav_error_mean_m']['worst']}); "
              f"cross-track mean {v['cross_track_mean_m']['median']} m (worst {v['cross_track_mean_m']['worst']}), "
              f"within 1 m {v['cross_track_within_1m']['median']}; depth error max {v['depth_error_max_m']['worst']} m; "
              f"speed {v['x_real_time_cpu']['median']}x real time per CPU second "
              f"({v['x_real_time_wall']['median']}x wall)")
    b2 = res["bundled"]["ranges_every_2s"]
    res["met"] = {
        "bayview_nav_30s": res["bayview"].get("ranges_every_30s", {}).get("met"),
        "bayview_nav_2s": res["bayview"].get("ranges_every_2s", {}).get("met"),
        "bundled_nav_2s": b2["nav_error_mean_m"]["worst"] <= TARGETS["nav_2s_m"],
        "bundled_nav_30s": (res["bundled"].get("ranges_every_30s", {}).get("nav_error_mean_m", {})
                            .get("worst", 1e9) or 1e9) <= TARGETS["nav_30s_m"],
        "cross_track_mean": b2["cross_track_mean_m"]["worst"] <= TARGETS["cross_track_mean_m"],
        "cross_track_within_1m": b2["cross_track_within_1m"]["worst"] >= TARGETS["cross_track_within_1m"],
        "depth": b2["depth_error_max_m"]["worst"] <= TARGETS["depth_m"],
        "coverage": b2["coverage"]["worst"] >= TARGETS["coverage"],
        # one process per CPU second, or two by their critical path (what two idle cores
        # take); the wall clock of this shared machine is reported beside it
        "speed": max(sp["one_process"]["x_cpu"] or 0,
                     sp["two_processes"]["x_critical_path"] or 0) >= TARGETS["x_real_time"],
        "speed_wall_this_run": max(sp["two_processes"]["x_wall"] or 0,
                                   sp["one_process"]["x_wall"] or 0) >= TARGETS["x_real_time"]}
    print("met:", res["met"])
    _write(res)
    return 0


def _write(res: dict, keep_other_sections: bool = False) -> None:
    """The results file; `keep_other_sections` (--speed-only) replaces only what was measured,
    keeping the last full run's accuracy sections beside it."""
    out = ROOT / "tests" / "bench" / "results" / "dryrun.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    if keep_other_sections and out.exists():
        try:
            old = json.loads(out.read_text())
            old["met_of_last_full_run"] = old.pop("met", old.get("met_of_last_full_run"))
            res = {**old, **res}
        except ValueError:
            pass
    out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    sys.exit(main())
