"""`fleetplan mavlink upload|download|bridge|vehicle`: one MAVLink vehicle, from a laptop on its
tether or radio, or as a fleet agent under the dispatcher.

    fleetplan mavlink upload PLAN_DIR --vehicle auv3 --device udpout:192.168.2.2:14550
    fleetplan mavlink download --device udpin:0.0.0.0:14550 --out held.waypoints
    fleetplan mavlink bridge --vehicle auv3 --device udpin:0.0.0.0:14550 --fleet F --connect tcp/10.0.0.1:7447 --key fleet.key
    fleetplan mavlink vehicle PLAN_DIR --vehicle auv3 --listen udpin:127.0.0.1:14560   # a simulated one

A link failure (no heartbeat, the vehicle's refusal, a dropped link) prints one line with the
reason and exits 1; a bad argument or plan exits 2.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from fleetplan.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "mavlink", help="upload to / download from / simulate one MAVLink (ArduSub) vehicle",
        description="Talk to one MAVLink vehicle over a pymavlink connection string: udpin:HOST:PORT, "
                    "udpout:HOST:PORT, tcp:HOST:PORT, or a serial port (/dev/ttyUSB0,57600).")
    sub = p.add_subparsers(dest="mavlink_command", metavar="ACTION")

    up = sub.add_parser("upload", help="upload one vehicle's part of a plan and verify it",
                        description="Wait for the vehicle's heartbeat, upload its mission (home, "
                                    "waypoints with depth as negative altitude, speed changes), read "
                                    "it back and compare. A failed upload is retried, then cleared.")
    up.add_argument("plan_dir", metavar="PLAN_DIR", type=Path, help="a plan directory (plan.json)")
    up.add_argument("--vehicle", required=True, metavar="NAME", help="the vehicle's name in the plan")
    _link_args(up)
    up.add_argument("--attempts", type=int, default=2, help="upload attempts before giving up (default 2)")
    up.add_argument("--no-verify", action="store_true", help="skip reading the mission back")
    up.set_defaults(func=run_upload)

    down = sub.add_parser("download", help="save the mission a vehicle holds as QGC WPL 110")
    _link_args(down)
    down.add_argument("--out", required=True, type=Path, metavar="FILE", help="the .waypoints file to write")
    down.set_defaults(func=run_download)

    br = sub.add_parser("bridge", help="one MAVLink vehicle as a fleet agent on Zenoh",
                        description="Stand in for a native agent: take this vehicle's mission from the "
                                    "dispatcher (uploaded over MAVLink, read back, compared, then "
                                    "acknowledged), obey the dispatcher's signed commands, and report the "
                                    "vehicle's telemetry as nav and status with a liveliness token.")
    br.add_argument("--vehicle", required=True, metavar="NAME", help="the vehicle's name in the plan")
    _link_args(br)
    br.add_argument("--fleet", required=True, help="the fleet's name")
    br.add_argument("--connect", required=True, action="append", metavar="ENDPOINT",
                    help="a Zenoh router or peer, e.g. tcp/10.0.0.1:7447 (repeatable)")
    br.add_argument("--key", required=True, type=Path, metavar="FILE", help="the fleet key (fleetplan keygen)")
    br.add_argument("--mode", choices=("client", "peer"), default="client", help="Zenoh mode (default client)")
    br.add_argument("--zenoh-config", type=Path, metavar="FILE", help="Zenoh's own configuration")
    br.add_argument("--plan", type=Path, metavar="PLAN_DIR",
                    help="fly this plan's waypoints (default: the plan in the dispatcher's mission)")
    br.add_argument("--dispatcher", default="dispatcher", help="the sender name to obey (default dispatcher)")
    br.add_argument("--sim", action="store_true",
                    help="dry run: keep the simulator's clock (fleetplan/<fleet>/sim/clock) instead of the wall's")
    br.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds (wall)")
    br.set_defaults(func=run_bridge)

    dr = sub.add_parser("dryrun", help="dry-run a mixed fleet: some vehicles MAVLink, the rest native",
                        description="The in-process dry run (as `fleetplan dryrun`) with the vehicles named "
                                    "by --mavlink flown by an autopilot's guidance over their MAVLink mission "
                                    "(waypoints, acceptance radius, speed items) and the bridge's schedule "
                                    "keeper, in the same simulated world; writes the same run directory.")
    dr.add_argument("plan_dir", type=Path, metavar="PLAN_DIR")
    dr.add_argument("--mavlink", action="append", required=True, metavar="NAME",
                    help="a vehicle flown as a MAVLink vehicle (repeatable)")
    dr.add_argument("--out", type=Path, required=True, metavar="RUN_DIR")
    dr.add_argument("--seed", type=int, default=0)
    dr.add_argument("--no-keeper", dest="keeper", action="store_false",
                    help="fly the MAVLink vehicles on waypoints and leg speeds alone")
    dr.add_argument("--no-picture", dest="picture", action="store_false", help="skip run.png")
    dr.set_defaults(func=run_dryrun)

    veh = sub.add_parser("vehicle", help="run a simulated ArduSub-like MAVLink vehicle",
                         description="A simulated submarine speaking MAVLink: heartbeat, the mission "
                                     "protocol, telemetry, and once armed and started it flies its "
                                     "uploaded waypoints. Stops after --duration or on Ctrl-C.")
    veh.add_argument("plan_dir", metavar="PLAN_DIR", type=Path, nargs="?",
                     help="start at this plan's home for --vehicle (optional)")
    veh.add_argument("--vehicle", metavar="NAME", help="which vehicle's home to start at")
    veh.add_argument("--listen", required=True, metavar="CONNECTION",
                     help="its connection, e.g. udpin:127.0.0.1:14560")
    veh.add_argument("--start", metavar="LAT,LON", help="start position when no plan is given")
    veh.add_argument("--time-scale", type=float, default=1.0, help="fly this many times faster than real time")
    veh.add_argument("--system", type=int, default=1, help="MAVLink system id (default 1)")
    veh.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    veh.set_defaults(func=run_vehicle)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _link_args(p) -> None:
    p.add_argument("--device", required=True, metavar="CONNECTION",
                   help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial port[,BAUD]")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the heartbeat (default 10)")
    p.add_argument("--sysid", type=int, default=None, help="the vehicle's MAVLink system id (default: the first seen)")


def _fail(exc) -> int:
    print(f"fleetplan: {exc}", file=sys.stderr)
    return 1


def run_upload(args) -> int:
    from fleetplan.mavlink.link import Link, LinkError
    from fleetplan.mavlink.mission_items import plan_mission
    from fleetplan.mavlink.upload import load_mission
    from fleetplan.plan import read_plan

    plan = read_plan(args.plan_dir)
    names = [v.name for v in plan.vehicles]
    if args.vehicle not in names:
        raise UserError(f"no vehicle '{args.vehicle}' in the plan (it has {', '.join(names)})",
                        path=Path(args.plan_dir) / "plan.json", key="vehicles")
    if args.attempts < 1:
        raise UserError("--attempts must be at least 1", key="attempts")
    items = plan_mission(plan, args.vehicle)
    t0 = time.monotonic()
    link = Link.open(args.device)
    try:
        target = link.wait_vehicle(args.timeout, system=args.sysid)
        report = load_mission(link, items, attempts=args.attempts, verify=not args.no_verify)
    except LinkError as exc:
        return _fail(f"{args.vehicle}: {exc}")
    finally:
        link.close()
    what = "loaded and verified" if report.verified else "loaded (not verified)"
    extra = "".join(f"; {n}" for n in report.notes)
    if report.upload.rerequested or report.upload.resent:
        extra += f"; {report.upload.rerequested} item(s) re-requested, {report.upload.resent} re-sent"
    print(f"{args.vehicle}: {report.items} mission items {what} on system {target.system} "
          f"({target.type_name}, {target.autopilot_name}) in {time.monotonic() - t0:.1f} s, "
          f"attempt {report.attempts}{extra}")
    return 0


def run_download(args) -> int:
    from fleetplan.mavlink.download import save_wpl
    from fleetplan.mavlink.link import Link, LinkError
    from fleetplan.mavlink.upload import download

    link = Link.open(args.device)
    try:
        link.wait_vehicle(args.timeout, system=args.sysid)
        items = download(link)
    except LinkError as exc:
        return _fail(exc)
    finally:
        link.close()
    save_wpl(items, args.out)
    print(f"wrote {len(items)} mission items to {args.out}")
    return 0


def run_bridge(args) -> int:
    import threading

    from fleetplan.bus.auth import Signer, Verifier, load_key
    from fleetplan.bus.session import open_session
    from fleetplan.mavlink.bridge import EpochClock, MavlinkBridge, SimClockFollower
    from fleetplan.mavlink.link import LinkError
    from fleetplan.plan import read_plan

    key = load_key(args.key)
    plan = read_plan(args.plan) if args.plan else None
    if plan is not None and args.vehicle not in {v.name for v in plan.vehicles}:
        raise UserError(f"no vehicle '{args.vehicle}' in the plan", path=args.plan, key="vehicles")
    log = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    with open_session(mode=args.mode, connect=args.connect, config_file=args.zenoh_config) as session:
        clock = (SimClockFollower(session, args.fleet) if args.sim
                 else EpochClock(plan.epoch.timestamp() if plan else None))
        bridge = MavlinkBridge(args.vehicle, args.device, plan, session=session, fleet=args.fleet,
                               signer=Signer(key, args.fleet, args.vehicle), clock=clock,
                               verifier=Verifier(key, args.fleet), command_senders={args.dispatcher},
                               heartbeat_timeout_s=args.timeout, system=args.sysid, log=log)
        try:
            target = bridge.start()
        except LinkError as exc:
            bridge.close()
            return _fail(f"{args.vehicle}: {exc}")
        t = target.link.target
        log(f"{args.vehicle}: MAVLink system {t.system} ({t.type_name}) on {args.device}; "
            f"waiting for the dispatcher's mission on fleet {args.fleet}")
        stop = threading.Event()
        import signal
        # a dry run ends its bridges with SIGTERM: close the link and the session cleanly
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        end = None if args.duration is None else time.monotonic() + args.duration
        try:
            while not stop.wait(0.2) and (end is None or time.monotonic() < end):
                pass
        except KeyboardInterrupt:
            pass
        finally:
            bridge.close()
    return 0


def run_dryrun(args) -> int:
    from fleetplan.mavlink.mixed import mixed_dry_run, write_mixed_run
    from fleetplan.outdir import staged_output
    from fleetplan.plan import read_plan
    from fleetplan.progress import Progress

    plan = read_plan(args.plan_dir)
    names = {v.name for v in plan.vehicles}
    for n in args.mavlink:
        if n not in names:
            raise UserError(f"no vehicle '{n}' in the plan (it has {', '.join(sorted(names))})",
                            path=Path(args.plan_dir) / "plan.json", key="vehicles")
    t0 = min(v.waypoints[0].t for v in plan.vehicles if v.waypoints)
    t1 = max(v.waypoints[-1].t for v in plan.vehicles if v.waypoints)
    progress = Progress("mixed dry run", t1 - t0, stream=sys.stderr)
    try:
        result = mixed_dry_run(plan, set(args.mavlink), seed=args.seed, keep_schedule=args.keeper,
                               progress=progress)
    finally:
        progress.close()
    with staged_output(args.out) as stage:
        summary = write_mixed_run(result, stage, picture=args.picture)
    print(f"wrote {args.out}: coverage {summary['coverage']:.3f} with {', '.join(sorted(args.mavlink))} "
          f"as MAVLink vehicle(s)")
    return 0


def run_vehicle(args) -> int:
    import threading

    from fleetplan.mavlink.mission_items import home_of
    from fleetplan.mavlink.vehicle import serve_mavlink_vehicle

    start = None
    if args.plan_dir is not None:
        from fleetplan.plan import read_plan
        plan = read_plan(args.plan_dir)
        if not args.vehicle:
            raise UserError("--vehicle NAME is needed with PLAN_DIR", key="vehicle")
        try:
            start = home_of(plan, plan.vehicle(args.vehicle))[:2]
        except KeyError:
            raise UserError(f"no vehicle '{args.vehicle}' in the plan", path=args.plan_dir, key="vehicles") from None
    elif args.start:
        try:
            lat, lon = (float(v) for v in args.start.split(","))
        except ValueError:
            raise UserError(f"--start '{args.start}' must be LAT,LON in degrees", key="start") from None
        start = (lat, lon)
    if args.time_scale <= 0:
        raise UserError("--time-scale must be positive", key="time-scale")
    stop = threading.Event()
    if args.duration is not None:
        timer = threading.Timer(args.duration, stop.set)
        timer.daemon = True
        timer.start()
    print(f"simulated MAVLink vehicle (system {args.system}) on {args.listen}", flush=True)
    try:
        serve_mavlink_vehicle(args.listen, start=start, time_scale=args.time_scale, stop=stop,
                              system=args.system)
    except KeyboardInterrupt:
        stop.set()
    except OSError as exc:
        raise UserError(f"cannot listen on '{args.listen}': {exc}", key="listen") from None
    return 0
