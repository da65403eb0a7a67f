"""The MAVLink mission protocol, ground side: upload, read back, compare, clear.

Upload: MISSION_COUNT, then answer each MISSION_REQUEST_INT with MISSION_ITEM_INT (and a
vehicle that asks with the legacy MISSION_REQUEST with MISSION_ITEM), until the vehicle's
MISSION_ACK. A silent link is met by re-sending what the vehicle last needed (the count, or
the item it last asked for, which makes it ask again for the next), a bounded number of times.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT per item, MISSION_ACK.

`load_mission` is what an operator and the dispatcher use: upload, read back, compare, and
only then report the mission loaded. A failed attempt is retried (unless the vehicle's answer
cannot change, e.g. MAV_MISSION_NO_SPACE); a mission that still fails is cleared with
MISSION_CLEAR_ALL, because ArduPilot stores items as they arrive and would otherwise hold the
first part of the new mission, and the error carries the vehicle's own reason.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from fleetplan.mavlink.link import Link, LinkError, mav
from fleetplan.mavlink.mission_items import (MAV_MISSION_TYPE_MISSION, WireItem, differences,
                                             from_message, legacy_xy)

ITEM_TIMEOUT_S = 1.0     # ArduPilot's own re-request interval is 1 s; QGC waits 1.5 s
MAX_RESENDS = 5          # consecutive silent periods before the link is declared lost
ATTEMPTS = 2
# answers that another attempt will not change
PERMANENT = {"MAV_MISSION_NO_SPACE", "MAV_MISSION_UNSUPPORTED", "MAV_MISSION_UNSUPPORTED_FRAME",
             "MAV_MISSION_DENIED", "MAV_MISSION_INVALID", "MAV_MISSION_INVALID_PARAM1",
             "MAV_MISSION_INVALID_PARAM2", "MAV_MISSION_INVALID_PARAM3", "MAV_MISSION_INVALID_PARAM4",
             "MAV_MISSION_INVALID_PARAM5_X", "MAV_MISSION_INVALID_PARAM6_Y", "MAV_MISSION_INVALID_PARAM7"}


def result_name(result: int) -> str:
    e = mav.enums["MAV_MISSION_RESULT"].get(result)
    return e.name if e else f"MAV_MISSION_RESULT({result})"


@dataclass
class TransferStats:
    items: int = 0
    resent: int = 0            # our re-sends after silence
    rerequested: int = 0       # items the vehicle asked for again (lost on the way)
    legacy: bool = False       # the vehicle asked with MISSION_REQUEST (float lat/lon)


@dataclass
class LoadReport:
    items: int
    attempts: int
    upload: TransferStats
    verified: bool
    notes: list[str] = field(default_factory=list)


def _target(link: Link):
    if link.target is None:
        raise LinkError("no vehicle on the link yet (wait for its heartbeat first)")
    return link.target.system, link.target.component


def send_item(link: Link, item: WireItem, *, legacy: bool) -> None:
    ts, tc = _target(link)
    if legacy:
        x, y = legacy_xy(item)
        link.send("mission_item", ts, tc, item.seq, item.frame, item.command, item.current,
                  item.autocontinue, *item.params, x, y, item.z, MAV_MISSION_TYPE_MISSION)
    else:
        link.send("mission_item_int", ts, tc, item.seq, item.frame, item.command, item.current,
                  item.autocontinue, *item.params, item.x, item.y, item.z, MAV_MISSION_TYPE_MISSION)


def upload(link: Link, items: list[WireItem], *, item_timeout_s: float = ITEM_TIMEOUT_S,
           max_resends: int = MAX_RESENDS) -> TransferStats:
    """One upload attempt; returns on the vehicle's MAV_MISSION_ACCEPTED, raises LinkError otherwise."""
    ts, tc = _target(link)
    n = len(items)
    stats = TransferStats(items=n)
    sent: set[int] = set()
    last = None                 # seq of the item last sent, None while only the count is out
    silent = 0
    link.send("mission_count", ts, tc, n, MAV_MISSION_TYPE_MISSION)
    while True:
        msg = link.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], item_timeout_s)
        if msg is None:
            silent += 1
            if silent > max_resends:
                if len(sent) == n:
                    raise LinkError(f"no MISSION_ACK after the last of {n} items", reason="no_final_ack")
                where = "before the first item" if last is None else f"after item {last} of {n}"
                raise LinkError(f"link lost during upload ({where}; no answer in "
                                f"{silent * item_timeout_s:.0f} s)", reason="timeout")
            stats.resent += 1
            if last is None:
                link.send("mission_count", ts, tc, n, MAV_MISSION_TYPE_MISSION)
            else:
                send_item(link, items[last], legacy=stats.legacy)
            continue
        if getattr(msg, "mission_type", 0) != MAV_MISSION_TYPE_MISSION:
            continue
        silent = 0
        if msg.get_type() == "MISSION_ACK":
            name = result_name(msg.type)
            if msg.type == mav.MAV_MISSION_ACCEPTED:
                if len(sent) == n:
                    return stats
                continue   # an ACK left over from an earlier exchange: keep going
            raise LinkError(f"vehicle rejected the mission: {name}"
                            + (f" (after item {last} of {n})" if last is not None else ""),
                            reason=name, permanent=name in PERMANENT)
        seq = msg.seq
        if not 0 <= seq < n:
            continue
        if msg.get_type() == "MISSION_REQUEST":
            stats.legacy = True
        if seq in sent:
            stats.rerequested += 1
        send_item(link, items[seq], legacy=msg.get_type() == "MISSION_REQUEST")
        sent.add(seq)
        last = seq


def download(link: Link, *, item_timeout_s: float = ITEM_TIMEOUT_S,
             max_resends: int = MAX_RESENDS) -> list[WireItem]:
    """Read the vehicle's mission (seq 0 = home on ArduPilot)."""
    ts, tc = _target(link)
    count = None
    for _ in range(max_resends + 1):
        link.send("mission_request_list", ts, tc, MAV_MISSION_TYPE_MISSION)
        msg = link.recv("MISSION_COUNT", item_timeout_s)
        if msg is not None and getattr(msg, "mission_type", 0) == MAV_MISSION_TYPE_MISSION:
            count = msg.count
            break
    if count is None:
        raise LinkError("no MISSION_COUNT in answer to MISSION_REQUEST_LIST", reason="timeout")
    items: list[WireItem] = []
    for seq in range(count):
        for _ in range(max_resends + 1):
            link.send("mission_request_int", ts, tc, seq, MAV_MISSION_TYPE_MISSION)
            msg = _recv_item(link, seq, item_timeout_s)
            if msg is not None:
                items.append(from_message(msg))
                break
        else:
            raise LinkError(f"link lost during download (item {seq} of {count})", reason="timeout")
    link.send("mission_ack", ts, tc, mav.MAV_MISSION_ACCEPTED, MAV_MISSION_TYPE_MISSION)
    return items


def _recv_item(link: Link, seq: int, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        msg = link.recv(["MISSION_ITEM_INT", "MISSION_ITEM"], left)
        if msg is None:
            return None
        if msg.seq == seq and getattr(msg, "mission_type", 0) == MAV_MISSION_TYPE_MISSION:
            return msg
    return None


def clear(link: Link, *, timeout_s: float = ITEM_TIMEOUT_S, tries: int = 3) -> bool:
    """MISSION_CLEAR_ALL until the vehicle acknowledges it; False when it never does."""
    ts, tc = _target(link)
    for _ in range(tries):
        link.send("mission_clear_all", ts, tc, MAV_MISSION_TYPE_MISSION)
        msg = link.recv("MISSION_ACK", timeout_s)
        if msg is not None and getattr(msg, "mission_type", 0) == MAV_MISSION_TYPE_MISSION:
            return msg.type == mav.MAV_MISSION_ACCEPTED
    return False


def load_mission(link: Link, items: list[WireItem], *, attempts: int = ATTEMPTS,
                 item_timeout_s: float = ITEM_TIMEOUT_S, max_resends: int = MAX_RESENDS,
                 verify: bool = True) -> LoadReport:
    """Upload, read back and compare; retried; on failure the partial mission is cleared and a
    LinkError names the vehicle's reason and whether the clear succeeded."""
    last: LinkError | None = None
    for attempt in range(1, attempts + 1):
        try:
            notes = []
            try:
                stats = upload(link, items, item_timeout_s=item_timeout_s, max_resends=max_resends)
            except LinkError as exc:
                # every item went out and only the ACK is missing: what the vehicle holds decides
                if exc.reason != "no_final_ack" or not verify:
                    raise
                stats = TransferStats(items=len(items))
                notes.append("the vehicle's final MISSION_ACK never came; loaded as read back")
            if stats.legacy:
                notes.append("vehicle used legacy MISSION_REQUEST: lat/lon sent as float32 (~0.6 m)")
            if not verify:
                return LoadReport(len(items), attempt, stats, False, notes)
            got = download(link, item_timeout_s=item_timeout_s, max_resends=max_resends)
            diff = differences(items, got, legacy=stats.legacy)
            if diff:
                raise LinkError("mission read back differs from the one sent: " + "; ".join(diff[:3])
                                + (f" (+{len(diff) - 3} more)" if len(diff) > 3 else ""),
                                reason="verify_mismatch")
            return LoadReport(len(items), attempt, stats, True, notes)
        except LinkError as exc:
            last = exc
            if exc.permanent:
                break
    assert last is not None
    try:
        cleared = clear(link, timeout_s=item_timeout_s)
    except LinkError:
        cleared = False
    tail = ("partial mission cleared" if cleared else
            "could NOT clear the partial mission (no answer): do not start this vehicle until "
            "its mission is checked")
    raise LinkError(f"mission not loaded after {attempt} attempt(s): {last}; {tail}",
                    reason=last.reason, permanent=last.permanent)
