"""NMEA 0183 receiver logs: RMC, GGA, GLL, VTG, HDT, ZDA from any talker.

A log is a stream of sentences, a few per fix. Sentences carrying a time (RMC, GGA, GLL, ZDA)
open or join the fix at that instant; VTG and HDT carry none and belong to the fix just read.
Only RMC and ZDA carry a date, so the others take theirs from the nearest dated sentence
(a time of day falling by more than 12 h is the midnight rollover). Faults in a real log —
bad checksums, AIS and proprietary sentences, a receiver clock stepping back — are skipped,
counted and reported, never fatal.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from functools import lru_cache
from datetime import date, datetime, time, timedelta, timezone
from pathlib import Path

import numpy as np
import pynmea2

from fleetplan.track import ShipTrack
from fleetplan.tracks.source import NMEA_START
from fleetplan.tracks.trajectory import KNOT_MPS, build_track, check_position, longest_run

_TIMED = {"RMC", "GGA", "GLL", "ZDA"}
_UNTIMED = {"VTG", "HDT", "THS"}
_HALF_DAY_S = 43200.0
_JUMP_AHEAD_S = 60.0    # a fix this far ahead of the one before, followed by earlier ones, is the fault
NOMINAL_DATE = date(1970, 1, 1)


@dataclass
class _Event:
    line: int
    kind: str
    talker: str = ""
    tod_s: float | None = None         # seconds of the UTC day
    day: date | None = None
    lat: float | None = None
    lon: float | None = None
    sog_mps: float | None = None
    cog_deg: float | None = None
    gyro_deg: float | None = None
    invalid: bool = False               # the receiver itself flagged the position as no fix


@dataclass
class _Fix:
    when: datetime
    line: int
    lat: float | None = None
    lon: float | None = None
    pos_rank: int = 99
    sog_mps: float | None = None
    cog_deg: float | None = None
    gyro_deg: float | None = None
    sentences: set = field(default_factory=set)


_POS_RANK = {"RMC": 0, "GGA": 1, "GLL": 2}


def _num(value) -> float | None:
    if value is None or value == "":
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if np.isfinite(x) else None


@lru_cache(maxsize=64)
def _ddmmyy(text: str) -> date | None:
    """RMC's date field (pynmea2's strptime on every sentence dominated the read)."""
    if len(text) != 6 or not text.isdigit():
        return None
    yy = int(text[4:])
    try:  # NMEA's two-digit year: 80..99 are 1980s-90s (GPS began 1980), the rest 2000s
        return date(1900 + yy if yy >= 80 else 2000 + yy, int(text[2:4]), int(text[:2]))
    except ValueError:
        return None


def _tod(ts) -> float | None:
    if not isinstance(ts, time):
        return None
    return ts.hour * 3600.0 + ts.minute * 60.0 + ts.second + ts.microsecond * 1e-6


def _event(msg, line: int) -> _Event | None:
    kind = msg.sentence_type
    ev = _Event(line=line, kind=kind)
    if kind == "RMC":
        ev.tod_s = _tod(msg.timestamp)
        ev.day = _ddmmyy(msg.data[8] if len(msg.data) > 8 else "")
        ev.invalid = msg.status != "A" or getattr(msg, "mode_indicator", "") == "N"
        if not ev.invalid and msg.lat and msg.lon:
            ev.lat, ev.lon = float(msg.latitude), float(msg.longitude)
            sog = _num(msg.spd_over_grnd)
            ev.sog_mps = None if sog is None else sog * KNOT_MPS
            ev.cog_deg = _num(msg.true_course)
    elif kind == "GGA":
        ev.tod_s = _tod(msg.timestamp)
        qual = _num(msg.gps_qual)
        ev.invalid = not qual
        if qual and qual > 0 and msg.lat and msg.lon:
            ev.lat, ev.lon = float(msg.latitude), float(msg.longitude)
    elif kind == "GLL":
        ev.tod_s = _tod(msg.timestamp)
        ev.invalid = msg.status != "A" or getattr(msg, "faa_mode", "") == "N"
        if not ev.invalid and msg.lat and msg.lon:
            ev.lat, ev.lon = float(msg.latitude), float(msg.longitude)
    elif kind == "ZDA":
        ev.tod_s = _tod(msg.timestamp)
        try:
            ev.day = date(int(msg.year), int(msg.month), int(msg.day))
        except (TypeError, ValueError):
            ev.day = None
    elif kind == "VTG":
        if getattr(msg, "faa_mode", "") == "N":
            return ev
        ev.cog_deg = _num(msg.true_track)
        sog = _num(msg.spd_over_grnd_kts)
        ev.sog_mps = None if sog is None else sog * KNOT_MPS
        if sog is None and _num(msg.spd_over_grnd_kmph) is not None:
            ev.sog_mps = _num(msg.spd_over_grnd_kmph) / 3.6
    elif kind == "HDT":
        ev.gyro_deg = _num(msg.heading)
    else:
        return None
    if kind in _TIMED and ev.tod_s is None:
        return None
    return ev


def _ths(sentence: str, line: int) -> _Event | None:
    """`$--THS,hhh.hh,m`: true heading with a mode (A autonomous, E estimated; V M S not usable)."""
    fields = sentence.split("*")[0].split(",")
    if sentence[3:6] != "THS" or len(fields) < 3:
        return None
    heading = _num(fields[1])
    if heading is None or fields[2].strip() not in ("A", "E"):
        return _Event(line=line, kind="THS")
    return _Event(line=line, kind="THS", gyro_deg=heading)


def _date_events(events: list[_Event]) -> tuple[list[datetime | None], bool]:
    """Absolute UTC times for the timed events; False when the log has no date at all."""
    timed = [i for i, e in enumerate(events) if e.tod_s is not None]
    whens: list[datetime | None] = [None] * len(events)
    dated = [i for i in timed if events[i].day is not None]
    has_date = bool(dated)
    first = dated[0] if dated else (timed[0] if timed else None)
    if first is None:
        return whens, has_date

    def at(day: date, tod: float) -> datetime:
        return datetime.combine(day, time(0), tzinfo=timezone.utc) + timedelta(seconds=tod)

    day = events[first].day or NOMINAL_DATE
    prev = at(day, events[first].tod_s)
    # forward from the first dated sentence
    for i in timed[timed.index(first):]:
        e = events[i]
        if e.day is not None and e.kind in ("ZDA", "RMC"):
            day = e.day
            cur = at(day, e.tod_s)
        else:
            cur = at(day, e.tod_s)
            if (prev - cur).total_seconds() > _HALF_DAY_S:
                day += timedelta(days=1)
                cur = at(day, e.tod_s)
        whens[i], prev = cur, cur
    # backward to the start of the log, for the undated sentences before the first date
    day = events[first].day or NOMINAL_DATE
    nxt = at(day, events[first].tod_s)
    for i in reversed(timed[:timed.index(first)]):
        e = events[i]
        cur = at(day, e.tod_s)
        if (cur - nxt).total_seconds() > _HALF_DAY_S:
            day -= timedelta(days=1)
            cur = at(day, e.tod_s)
        whens[i], nxt = cur, cur
    return whens, has_date


def _one_position_source(events: list[_Event]) -> tuple[list[_Event], list[str]]:
    """Drop positions of a second receiver that interleave with the main one's.

    A ship's log often multiplexes two receivers (GP and IN, say) whose clocks and antennas
    differ by a little; interleaved, their fixes would seem to jump back and forth, so only the
    talker with most positions is kept where both speak. One receiver may also use two talker
    ids, either for the same instants (GNRMC with GPGGA) or in turn (GN while it tracks GLONASS,
    GP when it does not): those positions do not interleave and are kept. Untimed sentences
    (HDT from the gyro, VTG) and ZDA are kept whoever sends them.
    """
    talkers = Counter(e.talker for e in events if e.lat is not None)
    if len(talkers) < 2:
        return events, []
    main, _ = talkers.most_common(1)[0]
    main_tod = np.unique([round(e.tod_s, 3) for e in events
                          if e.talker == main and e.lat is not None and e.tod_s is not None])
    interval_s = float(np.median(np.diff(main_tod))) if len(main_tod) > 1 else 1.0

    def foreign(e: _Event) -> bool:
        if e.kind not in _POS_RANK or e.talker == main or e.tod_s is None:
            return False
        k = np.searchsorted(main_tod, e.tod_s)
        near = min(abs(main_tod[j] - e.tod_s) for j in (k - 1, k) if 0 <= j < len(main_tod))
        return 5e-4 < near < interval_s

    marks = [foreign(e) for e in events]
    if not any(marks):
        return events, []
    dropped = Counter(e.talker for e, m in zip(events, marks) if m)
    others = ", ".join(f"{t} {n}" for t, n in sorted(dropped.items()))
    kept = [e for e, m in zip(events, marks) if not m]
    return kept, [f"positions from talker {main} where two receivers interleave; ignored "
                  f"{sum(dropped.values())} position sentences of the other ({others})"]


def read_nmea_track(path: Path, text: str) -> ShipTrack:
    skipped: Counter = Counter()
    first_line: dict[str, int] = {}
    other_types: Counter = Counter()

    def skip(reason: str, line: int) -> None:
        skipped[reason] += 1
        first_line.setdefault(reason, line)

    events: list[_Event] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        m = NMEA_START.search(line)
        if not m:
            skip("lines that are not NMEA sentences", n)
            continue
        sentence = line[m.start():]
        if sentence.startswith("!"):
            skip("AIS sentences (!AIVDM/!AIVDO and other '!' encapsulated ones)", n)
            continue
        if sentence.startswith("$P"):
            skip("proprietary sentences ($P…)", n)
            continue
        try:
            msg = pynmea2.parse(sentence, check=True)
        except pynmea2.ChecksumError as exc:
            reason = ("sentences without a checksum" if "missing" in str(exc.args[0])
                      else "sentences with bad checksums")
            skip(reason, n)
            continue
        except pynmea2.SentenceTypeError:
            # checksum good, type unknown to pynmea2: THS (true heading and status, NMEA 4)
            ev = _ths(sentence, n)
            if ev is None:
                other_types[sentence[3:6]] += 1
            else:
                events.append(ev)
            continue
        except Exception:  # noqa: BLE001 - untrusted bytes through a third-party parser: skip, count
            skip("sentences that would not parse", n)
            continue
        if isinstance(msg, pynmea2.ProprietarySentence) or not hasattr(msg, "sentence_type"):
            skip("proprietary sentences ($P…)", n)
            continue
        try:
            ev = _event(msg, n)
        except Exception:  # noqa: BLE001 - a field pynmea2 parsed but cannot convert
            skip("sentences that would not parse", n)
            continue
        if ev is None:
            if msg.sentence_type in _TIMED | _UNTIMED:
                skip(f"{msg.sentence_type} sentences without a valid time", n)
            else:
                other_types[msg.sentence_type] += 1
            continue
        if ev.lat is not None:
            check_position(ev.lat, ev.lon, path=path, line=n, what=f"{msg.sentence_type} fix")
        if ev.invalid:
            skip("positions flagged invalid by the receiver (RMC/GLL status V, GGA quality 0)", n)
        ev.talker = getattr(msg, "talker", "") or ""
        events.append(ev)

    events, other_source = _one_position_source(events)
    whens, has_date = _date_events(events)
    fixes: list[_Fix] = []           # instants with a position, strictly increasing
    pending: _Fix | None = None      # the instant being read; it may not have a position yet
    dropped = jumped = 0
    dropped_first: str | None = None
    for ev, when in zip(events, whens):
        if ev.tod_s is None:             # VTG, HDT: part of the fix just read
            if pending is not None:
                _merge(pending, ev)
            continue
        if pending is not None and when == pending.when:
            _merge(pending, ev)
            if pending.lat is not None and (not fixes or fixes[-1] is not pending):
                fixes.append(pending)
            continue
        last = fixes[-1].when if fixes else None
        if last is not None and when < last:
            if (len(fixes) >= 2 and fixes[-2].when < when
                    and (last - fixes[-2].when).total_seconds() > _JUMP_AHEAD_S):
                fixes.pop()
                jumped += 1
            else:
                if ev.lat is not None:
                    dropped += 1
                    if dropped_first is None:
                        dropped_first = (f"first at line {ev.line}: {when.time().isoformat()} after "
                                         f"{last.time().isoformat()}")
                pending = None           # and the untimed sentences that follow it
                continue
        if fixes and when == fixes[-1].when:
            pending = fixes[-1]
            _merge(pending, ev)
            continue
        pending = _Fix(when=when, line=ev.line)
        _merge(pending, ev)
        if pending.lat is not None:
            fixes.append(pending)

    usable = [f for f in fixes if f.lat is not None]
    report = list(other_source)
    run, leap = longest_run([f.when for f in usable])
    usable = usable[run]
    if leap:
        report.append(leap)
    if jumped:
        report.append(f"dropped {jumped} fix{'es' if jumped != 1 else ''} whose time jumped ahead of the "
                      "fixes around it")
    if dropped:
        report.append(f"dropped {dropped} fix{'es' if dropped != 1 else ''} whose time went backwards "
                      f"({dropped_first})")
    for reason, count in skipped.items():
        report.append(f"skipped {count} {reason}, first at line {first_line[reason]}")
    if other_types:
        kinds = ", ".join(f"{k} {v}" for k, v in sorted(other_types.items()))
        report.append(f"ignored sentences of other types ({kinds})")
    if usable and not has_date:
        report.append(f"no RMC or ZDA sentence gives the date; dates are nominal ({NOMINAL_DATE.isoformat()})")
    return build_track(
        path, [f.when for f in usable], [f.lat for f in usable], [f.lon for f in usable],
        lines=[f.line for f in usable],
        gyro_deg=[np.nan if f.gyro_deg is None else f.gyro_deg for f in usable],
        cog_deg=[np.nan if f.cog_deg is None else f.cog_deg for f in usable],
        speed_mps=[np.nan if f.sog_mps is None else f.sog_mps for f in usable],
        report=report)


def _merge(fix: _Fix, ev: _Event) -> None:
    fix.sentences.add(ev.kind)
    if ev.lat is not None and _POS_RANK.get(ev.kind, 99) < fix.pos_rank:
        fix.lat, fix.lon, fix.pos_rank = ev.lat, ev.lon, _POS_RANK[ev.kind]
        fix.line = ev.line
    if ev.gyro_deg is not None:
        fix.gyro_deg = ev.gyro_deg
    if ev.cog_deg is not None and (fix.cog_deg is None or ev.kind == "RMC"):
        fix.cog_deg = ev.cog_deg
    if ev.sog_mps is not None and (fix.sog_mps is None or ev.kind == "RMC"):
        fix.sog_mps = ev.sog_mps
