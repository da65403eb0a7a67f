"""CSV tables as CONTRACTS.md defines them: header row, `#` comment lines, extra columns ignored.

Reading validates as it goes and raises `UserError` naming the file and line of the first problem.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from fleetplan.errors import UserError

Table = dict[str, np.ndarray]


def read_csv(path: str | Path, *, required: Sequence[str], optional: Sequence[str] = (),
             text_columns: Sequence[str] = (), monotonic: str | None = None,
             strict_monotonic: bool = False) -> Table:
    """Read a CSV into column arrays (float, or str for `text_columns`).

    `monotonic` names a column that must not decrease (`strict_monotonic`: must increase).
    Missing optional columns are absent from the result. NaN and unparsable numbers are errors.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise UserError(f"cannot read file: {exc.strerror or exc}", path=path) from None
    if b"\x00" in raw:
        raise UserError("binary file, expected CSV text", path=path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UserError("not UTF-8 text, expected CSV", path=path) from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise UserError("empty file, expected a CSV header row", path=path)
    header_no, header_line = lines[0]
    header = [h.strip() for h in next(csv.reader([header_line]))]
    missing = [c for c in required if c not in header]
    if missing:
        raise UserError(f"missing column(s) {', '.join(missing)} (header has {', '.join(header)})",
                        path=path, line=header_no)
    wanted = [c for c in (*required, *optional) if c in header]
    index = {c: header.index(c) for c in wanted}
    if len(lines) == 1:
        raise UserError("header but no data rows", path=path, line=header_no)
    cols: dict[str, list] = {c: [] for c in wanted}
    for (n, line), row in zip(lines[1:], csv.reader(io.StringIO("\n".join(l for _, l in lines[1:])))):
        if len(row) < len(header):
            raise UserError(f"row has {len(row)} fields, header has {len(header)}", path=path, line=n)
        for c, i in index.items():
            cell = row[i].strip()
            if c in text_columns:
                cols[c].append(cell)
                continue
            try:
                value = float(cell)
            except ValueError:
                raise UserError(f"column '{c}': '{cell}' is not a number", path=path, line=n) from None
            if not math.isfinite(value):
                raise UserError(f"column '{c}': {cell} is not a finite number", path=path, line=n)
            cols[c].append(value)
        if monotonic and len(cols[monotonic]) > 1:
            prev, cur = cols[monotonic][-2], cols[monotonic][-1]
            if cur < prev or (strict_monotonic and cur == prev):
                raise UserError(f"column '{monotonic}' goes backwards ({cur} after {prev})",
                                path=path, line=n)
    return {c: (np.array(v, dtype=object if c in text_columns else float)) for c, v in cols.items()}


def format_cell(value: object) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value)) if math.isfinite(value) else ""
    return str(value)


def write_csv(path: str | Path, columns: Mapping[str, Sequence], *, comment: str | None = None,
              float_format: str = "%.6f") -> None:
    """Write equal-length columns; floats with `float_format` (enough for mm and µs).

    One %-format over many rows at a time: logs run to millions of rows, and per-cell
    formatting in Python was the slowest part of writing a run.
    """
    path = Path(path)
    names = list(columns)
    n = len(next(iter(columns.values()))) if names else 0
    fmts, arrays = [], []
    for name in names:
        arr = np.asarray(columns[name])
        if len(arr) != n:
            raise ValueError(f"column {name} has {len(arr)} rows, expected {n}")
        if arr.dtype.kind == "f":
            fmts.append(float_format)
            arrays.append(arr.astype(float))
        else:
            fmts.append("%s")
            arrays.append(np.array([str(v) for v in columns[name]], dtype=object))
    table = np.empty((n, len(names)), dtype=object)
    for j, arr in enumerate(arrays):
        table[:, j] = arr
    flat = table.ravel().tolist()
    row = ",".join(fmts) + "\n"
    chunk = 50_000
    with open(path, "w", newline="") as fh:
        if comment:
            for line in comment.splitlines():
                fh.write(f"# {line}\n")
        fh.write(",".join(names) + "\n")
        width = len(names)
        for start in range(0, n, chunk):
            k = min(chunk, n - start)
            fh.write((row * k) % tuple(flat[start * width:(start + k) * width]))
