"""Recorded traces for ``abfcert monitor run``: states at consecutive sampling instants.

Two formats, chosen by the file's extension:

* ``.csv``: a header row naming the columns, then one row per sampling instant;
* ``.jsonl`` / ``.ndjson``: one JSON object per line, keys naming the columns.

The columns must include every dimension of the monitor's grid (other columns are ignored); an
optional ``t`` (or ``time``) column gives the time in seconds, strictly increasing; without it
row i is at ``i·Δt``. Every value must be a finite number: a NaN, an infinity, text or a
missing value is refused naming its row and column (the CLI's exit code 2), never read as a
state.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from abfcert.errors import InputError
from abfcert.schema import parse_json, read_bytes

MAX_TRACE_BYTES = 1024 * 1024 * 1024
MAX_ROWS = 20_000_000
TIME_COLUMNS = ("t", "time")


@dataclass(frozen=True)
class Trace:
    """States (rows, columns in the monitor's dimension order) and their times (s)."""

    states: np.ndarray
    times: np.ndarray
    timed: bool


def _number(value: object, row: int, column: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise InputError(f"trace row {row}: {column} is not a number")
    try:
        x = float(value)
    except ValueError:
        raise InputError(f"trace row {row}: {column} is not a number ({value!r})") from None
    if not math.isfinite(x):
        raise InputError(f"trace row {row}: {column} is not a finite number ({value!r})")
    return x


def _records_csv(text: str) -> tuple[list[str], list[list[str]]]:
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise InputError("the trace is empty (no header row)") from None
    except csv.Error as exc:
        raise InputError(f"the trace is not valid CSV ({exc})") from None
    rows = []
    try:
        for r in reader:
            if r:
                rows.append(r)
                if len(rows) > MAX_ROWS:
                    raise InputError(f"the trace has more than {MAX_ROWS:,} rows")
    except csv.Error as exc:
        raise InputError(f"the trace is not valid CSV ({exc})") from None
    return [h.strip() for h in header], rows


def _table(header: list[str], rows: list[list[str]], dims: tuple[str, ...]) -> Trace:
    if len(set(header)) != len(header):
        raise InputError("the trace's header repeats a column")
    missing = [d for d in dims if d not in header]
    if missing:
        raise InputError(f"the trace has no column {missing[0]!r} (it needs {', '.join(dims)})")
    cols = [header.index(d) for d in dims]
    tcol = next((header.index(t) for t in TIME_COLUMNS if t in header and t not in dims), None)
    states = np.empty((len(rows), len(dims)))
    times = np.empty(len(rows))
    for i, r in enumerate(rows, start=1):
        if len(r) != len(header):
            raise InputError(f"trace row {i} has {len(r)} fields, the header {len(header)}")
        states[i - 1] = [_number(r[c].strip(), i, d) for c, d in zip(cols, dims, strict=True)]
        if tcol is not None:
            times[i - 1] = _number(r[tcol].strip(), i, header[tcol])
    return _finish(states, times, tcol is not None)


def _records_jsonl(data: bytes, dims: tuple[str, ...]) -> Trace:
    states: list[list[float]] = []
    times: list[float] = []
    timed: bool | None = None
    for i, line in enumerate(data.splitlines(), start=1):
        if not line.strip():
            continue
        obj = parse_json(line, what=f"trace line {i}")
        if not isinstance(obj, dict):
            raise InputError(f"trace line {i} is not a JSON object")
        try:
            states.append([_number(obj[d], i, d) for d in dims])
        except KeyError as exc:
            raise InputError(f"trace line {i} has no {exc.args[0]!r}") from None
        key = next((t for t in TIME_COLUMNS if t in obj and t not in dims), None)
        if timed is None:
            timed = key is not None
        if timed != (key is not None):
            raise InputError(f"trace line {i}: the time column must be on every line or none")
        if key is not None:
            times.append(_number(obj[key], i, key))
        if len(states) > MAX_ROWS:
            raise InputError(f"the trace has more than {MAX_ROWS:,} rows")
    arr = np.array(states, dtype=np.float64).reshape(-1, len(dims))
    return _finish(arr, np.array(times, dtype=np.float64), bool(timed))


def _finish(states: np.ndarray, times: np.ndarray, timed: bool) -> Trace:
    if states.shape[0] == 0:
        raise InputError("the trace has no rows")
    if timed and not (np.diff(times) > 0).all():
        raise InputError("the trace's time column must be strictly increasing")
    return Trace(states, times if timed else np.empty(0), timed)


def read_trace(path: str | Path, dims: tuple[str, ...]) -> Trace:
    """Read a trace file (see the module doc); :class:`InputError` for anything malformed."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".csv", ".jsonl", ".ndjson"):
        raise InputError(f"trace {p}: use a .csv or .jsonl file")
    data = read_bytes(p, what="trace", limit=MAX_TRACE_BYTES)
    if suffix == ".csv":
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise InputError("the trace is not UTF-8 text") from None
        header, rows = _records_csv(text)
        return _table(header, rows, dims)
    return _records_jsonl(data, dims)
