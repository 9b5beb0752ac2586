"""Results tables of sweeps and tuning runs: one row per run, Parquet (pyarrow) or CSV.

A table is always a complete file: every write goes to a temporary file beside it, which is
then renamed over it (atomic on POSIX), so a reader, a Ctrl-C or a kill of the process at
any moment finds either the previous or the new table, never half of one.
:class:`TableWriter` rewrites it from the rows in memory at most every ``interval`` seconds
(and at the end), so a crash of the process loses at most the rows of the last interval; a
sweep resumes from the table.
"""

from __future__ import annotations

import json
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

FORMATS = ("parquet", "csv")


def columns(rows: Iterable[Mapping[str, Any]]) -> list[str]:
    """Every column name, in the order of first appearance."""
    seen: dict[str, None] = {}
    for row in rows:
        for k in row:
            seen.setdefault(k, None)
    return list(seen)


def to_arrow(rows: list[Mapping[str, Any]], *, lists_as_text: bool = False,
             metadata: Mapping[str, str] | None = None, tail: Sequence[str] = (),
             text: Sequence[str] = ("error", "state")):
    """A ``pyarrow.Table`` of ``rows`` (a missing value is a null), the ``tail`` columns
    last; CSV wants lists as text. A column of nulls only is float64 (``text``: string)."""
    import pyarrow as pa

    names = columns(rows)
    names = [n for n in names if n not in tail] + [n for n in tail if n in names]
    data = {}
    for name in names:
        values = [r.get(name) for r in rows]
        if lists_as_text:
            values = [json.dumps(v) if isinstance(v, (list, tuple)) else v for v in values]
        arr = pa.array(values)
        if arr.type == pa.null():  # no value yet (never settled so far): keep a stable type
            arr = arr.cast(pa.string() if name in text else pa.float64())
        data[name] = arr
    table = pa.table(data) if data else pa.table({})
    if metadata:
        table = table.replace_schema_metadata({k: v for k, v in metadata.items()})
    return table


def _fmt(path: Path) -> str:
    fmt = path.suffix.lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"{path}: a results table is .parquet or .csv")
    return fmt


def write_table(path: Path, rows: list[Mapping[str, Any]],
                metadata: Mapping[str, str] | None = None, tail: Sequence[str] = ()) -> None:
    """Write ``rows`` to ``path`` (``.parquet`` or ``.csv``) atomically."""
    fmt = _fmt(path)
    table = to_arrow(rows, lists_as_text=fmt == "csv", metadata=metadata, tail=tail)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    if fmt == "parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, tmp)
    else:
        import pyarrow.csv as pacsv

        pacsv.write_csv(table, tmp)
    # No fsync: the rename is what keeps a reader, a Ctrl-C or a kill from seeing half a
    # table; an fsync, against a power cut, cost 10-50 ms per write here.
    os.replace(tmp, path)


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a table written by :func:`write_table` (lists back from their CSV text)."""
    fmt = _fmt(path)
    if fmt == "parquet":
        import pyarrow.parquet as pq

        rows = pq.read_table(path).to_pylist()
    else:
        import pyarrow.csv as pacsv

        rows = pacsv.read_csv(path).to_pylist()
        for row in rows:
            for k, v in row.items():
                if isinstance(v, str) and v.startswith("["):
                    try:
                        row[k] = json.loads(v)
                    except ValueError:
                        pass
    return rows


def read_metadata(path: Path) -> dict[str, str]:
    """The key-value metadata of a Parquet table (empty for CSV)."""
    if _fmt(path) != "parquet":
        return {}
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    return {k.decode(): v.decode() for k, v in meta.items() if not k.startswith(b"ARROW")}


class TableWriter:
    """Rows by key, kept in memory and written to ``path`` now and then (see module doc).

    ``order`` (of a row's key) sorts the rows of each write (a sweep: grid order), so a
    table's rows come in the same order whatever order the runs finished in.
    """

    def __init__(self, path: Path, rows: Iterable[Mapping[str, Any]] = (), *,
                 key: Callable[[Mapping[str, Any]], str],
                 order: Callable[[str], Any] | None = None,
                 metadata: Mapping[str, str] | None = None, interval: float = 2.0,
                 tail: Sequence[str] = ()) -> None:
        self.path = path
        self.tail = tuple(tail)
        self.key = key
        self.order = order
        self.metadata = dict(metadata or {})
        self.interval = interval
        self.rows: dict[str, Mapping[str, Any]] = {key(r): r for r in rows}
        # Each row's place in ``order``, computed once (a sweep's order is a JSON key: sorting
        # a table of 10 000 rows by it took 60 ms a write).
        self._rank: dict[str, Any] = ({k: order(k) for k in self.rows}
                                      if order is not None else {})
        self._dirty = False
        self._last = time.monotonic()
        self._write_s = 0.0
        self._times: deque[float] = deque(maxlen=3)
        self._writes = 0
        # pyarrow is imported now, before the runs start: imported at the first write, it
        # held the first rows back by 1-2 s on a busy machine.
        import pyarrow.csv  # noqa: F401
        import pyarrow.parquet  # noqa: F401

    def __contains__(self, key: str) -> bool:
        return key in self.rows

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, rows: Iterable[Mapping[str, Any]]) -> None:
        for r in rows:
            k = self.key(r)
            self.rows[k] = r
            if self.order is not None:
                self._rank[k] = self.order(k)
            self._dirty = True
        # A rewrite costs O(table): never more than ~5 % of the time, whatever the size.
        if self._dirty and time.monotonic() - self._last >= max(self.interval,
                                                                 20 * self._write_s):
            self.flush()

    def sorted_rows(self) -> list[Mapping[str, Any]]:
        """The rows, in ``order`` if given."""
        if self.order is None:
            return list(self.rows.values())
        return [self.rows[k] for k in sorted(self.rows, key=self._rank.__getitem__)]

    def flush(self, force: bool = False) -> None:
        if not (self._dirty or force):
            return
        rows = self.sorted_rows()
        t0 = time.monotonic()
        write_table(self.path, rows, self.metadata, self.tail)
        self._last = time.monotonic()
        # The cost of a write: the least of the last three, the very first left out (it warms
        # pyarrow up: on a busy machine it took 0.5 s, and 20 times that held every row of a
        # short sweep back for 10 s); a busy machine adds spikes; the cost grows with the
        # table.
        if self._writes:
            self._times.append(self._last - t0)
            self._write_s = min(self._times)
        self._writes += 1
        self._dirty = False
