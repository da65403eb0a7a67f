"""The Zenoh dry run: the simulator, one agent process per vehicle and the dispatcher, on loopback.

    summary = zenoh_dry_run(plan_dir, run_dir, endpoint="tcp/127.0.0.1:7447", fleet="dryrun", seed=0)

Separate OS processes (`fleetplan sim`, `fleetplan agent` x N, `fleetplan dispatch`), as they
would run deployed. The simulator's session is the run's router and the one listener, on
`endpoint`; every other process connects there in client mode, and so may an operator's
console. A fresh fleet key is written into the run directory (`fleet.key`, owner-only). The
run directory is the in-process dry run's (CONTRACTS.md), plus `dispatch.json`,
`dispatch_log.jsonl` and each process's log under `logs/`; it appears whole or not at all.

A mixed fleet: `mavlink={"auv2": "udp", "auv4": "tcp"}` makes those vehicles MAVLink vehicles.
The simulator serves each on a free loopback port (`fleetplan sim --mavlink
auv2=udpin:127.0.0.1:P`, or `tcpin:`) and flies it by its autopilot; a bridge process per
vehicle (`fleetplan mavlink bridge --device udpout:127.0.0.1:P --sim`, or `tcp:`) stands in for
its agent: the dispatcher's mission is uploaded over MAVLink and read back before it is
acknowledged, DEPLOY arms and starts it, its telemetry is its nav and status, and a stopped
heartbeat is its loss. The native agents stay in their lockstep; the MAVLink links are held to
the sim clock by a TIMESYNC handshake each sim second (fleetplan.mavlink.world_vehicle.sync_all),
so the whole run is the same in sim time however loaded the machine is.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from fleetplan.bus.auth import generate_key_file
from fleetplan.bus.session import check_endpoint
from fleetplan.errors import UserError
from fleetplan.outdir import staged_output


def free_endpoint(host: str = "127.0.0.1") -> str:
    with socket.socket() as s:
        s.bind((host, 0))
        return f"tcp/{host}:{s.getsockname()[1]}"


def _host_port(endpoint: str) -> tuple[str, int]:
    rest = endpoint.partition("/")[2]
    host, _, port = rest.rpartition(":")
    return host.strip("[]"), int(port)


def wait_listening(endpoint: str, timeout_s: float, proc: subprocess.Popen | None = None) -> None:
    host, port = _host_port(endpoint)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise UserError(f"the simulator exited (status {proc.returncode}) before listening on {endpoint}")
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise UserError(f"nothing listens on {endpoint} after {timeout_s:g} s", key="endpoint")


def free_port(kind: str = "tcp", host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM if kind == "udp" else socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def mavlink_links(kinds: dict[str, str], host: str = "127.0.0.1") -> dict[str, tuple[str, str]]:
    """{name: "udp"|"tcp"} -> {name: (vehicle-side connection, ground-side connection)} on free ports."""
    out = {}
    for name, kind in kinds.items():
        port = free_port(kind, host)
        out[name] = ((f"udpin:{host}:{port}", f"udpout:{host}:{port}") if kind == "udp"
                     else (f"tcpin:{host}:{port}", f"tcp:{host}:{port}"))
    return out


def parse_mavlink_names(entries, names) -> dict[str, str]:
    """`--mavlink auv2,auv4=tcp` (repeatable) -> {"auv2": "udp", "auv4": "tcp"}."""
    out: dict[str, str] = {}
    for entry in entries or ():
        for part in str(entry).split(","):
            part = part.strip()
            if not part:
                continue
            name, _, kind = part.partition("=")
            name, kind = name.strip(), (kind.strip() or "udp").lower()
            if name not in names:
                raise UserError(f"--mavlink: no vehicle '{name}' in the plan (it has {', '.join(names)})",
                                key="mavlink")
            if kind not in ("udp", "tcp"):
                raise UserError(f"--mavlink '{part}': the link is udp or tcp (e.g. {name}=tcp)", key="mavlink")
            if name in out:
                raise UserError(f"--mavlink: vehicle '{name}' named twice", key="mavlink")
            out[name] = kind
    return out


def _cmd(*args) -> list[str]:
    return [sys.executable, "-m", "fleetplan", *[str(a) for a in args]]


def zenoh_dry_run(plan_dir: str | Path, out: str | Path, *, endpoint: str | None = None, fleet: str = "dryrun",
                  seed: int = 0, faults: list[str] = (), sim_config: str | Path | None = None,
                  zenoh_config: str | Path | None = None, timeout_s: float = 3600.0, picture: bool = True,
                  quiet: bool = True, t_stop: float | None = None, mavlink: dict[str, str] | None = None) -> dict:
    from fleetplan.plan import read_plan

    plan_dir = Path(plan_dir)
    plan = read_plan(plan_dir)
    endpoint = check_endpoint(endpoint) if endpoint else free_endpoint()
    zc = ["--zenoh-config", zenoh_config] if zenoh_config else []
    links = mavlink_links(parse_mavlink_names([f"{n}={k}" for n, k in (mavlink or {}).items()],
                                              [v.name for v in plan.vehicles]))
    with staged_output(out) as stage:
        key = stage / "fleet.key"
        generate_key_file(key)
        logs = stage / "logs"
        logs.mkdir()
        procs: dict[str, subprocess.Popen] = {}
        files = []

        def start(name: str, argv: list[str]) -> None:
            fh = open(logs / f"{name}.log", "w")
            files.append(fh)
            procs[name] = subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                           env={**os.environ, "PYTHONUNBUFFERED": "1"})

        sim_args = ["sim", plan_dir, "--fleet", fleet, "--listen", endpoint, "--out", stage, "--seed", seed,
                    "--timeout", timeout_s, *zc]
        for f in faults:
            sim_args += ["--fault", f]
        if sim_config:
            sim_args += ["--sim-config", sim_config]
        if not picture:
            sim_args.append("--no-picture")
        if t_stop is not None:
            sim_args += ["--t-stop", t_stop]
        for name, (vehicle_side, _) in links.items():
            sim_args += ["--mavlink", f"{name}={vehicle_side}"]
        try:
            start("sim", _cmd(*sim_args))
            wait_listening(endpoint, 60.0, procs["sim"])
            for v in plan.vehicles:
                if v.name in links:
                    start(v.name, _cmd("mavlink", "bridge", "--vehicle", v.name, "--device", links[v.name][1],
                                       "--fleet", fleet, "--connect", endpoint, "--key", key, "--sim",
                                       "--timeout", 30.0, *zc))
                    continue
                start(v.name, _cmd("agent", "--name", v.name, "--fleet", fleet, "--connect", endpoint,
                                   "--key", key, "--sim", "--timeout", timeout_s, *zc))
            start("dispatcher", _cmd("dispatch", plan_dir, "--fleet", fleet, "--connect", endpoint, "--key", key,
                                     "--sim", "--out", stage, "--timeout", timeout_s, "--quiet", *zc))
            deadline = time.monotonic() + timeout_s + 120.0
            while procs["sim"].poll() is None and time.monotonic() < deadline:
                time.sleep(0.1)
            if procs["sim"].returncode is None:
                raise UserError(f"the Zenoh dry run did not finish within {timeout_s:g} s")
            if procs["sim"].returncode != 0:
                tail = (logs / "sim.log").read_text()[-2000:]
                raise UserError(f"the simulator failed (status {procs['sim'].returncode}): {tail.strip()}")
            for name in links:
                if procs[name].poll() is None:
                    procs[name].send_signal(signal.SIGTERM)     # a bridge serves until told to stop
            for name, p in procs.items():
                try:
                    p.wait(timeout=30.0)
                except subprocess.TimeoutExpired:
                    p.send_signal(signal.SIGTERM)
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.kill()
                    p.wait(timeout=10.0)
            for fh in files:
                fh.close()
        summary = json.loads((stage / "summary.json").read_text())
    return summary
