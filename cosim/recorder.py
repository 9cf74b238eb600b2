"""The recorder: the master copies each due row of recorded signals into a chunk; full chunks
go to a sink, so memory stays bounded however long a run is.

Signals are recorded in *groups* of one rate: a group with ``every = m`` ticks has a row at
ticks ``0, m, 2m, ...`` (time ``r * m * h``); row 0 holds the values after initialization.
``record: [...]`` is one group of every tick; ``record: {every: 10 ms, signals: [...]}`` and
per-signal ``{signal: x, every: 10 ms}`` make others.

Sinks: :class:`MemorySink` keeps the chunks (``exocosim.simulate``); the run folder's
:class:`cosim.signal_log.LogSink` appends them to a file as they fill (``exocosim run``), so a
run that is killed or crashes keeps all but the last chunk. A chunk holds at most
:data:`CHUNK_BYTES` and :data:`CHUNK_ROWS`, and about :data:`CHUNK_WALL_S` of wall time: the
first holds :data:`FIRST_ROWS` rows, and each flush sizes the next from the rows per second
just measured (no clock is read per tick).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

#: a chunk holds at most this many bytes and rows (rows are flushed when either is reached)
CHUNK_BYTES = 4 * 1024 * 1024
CHUNK_ROWS = 8192
#: wall time a chunk should take to fill, and the rows of the first chunk
CHUNK_WALL_S = 0.5
FIRST_ROWS = 16


@dataclass(frozen=True)
class Group:
    """Signals recorded at one rate: ``every`` ticks between rows."""

    every: int
    columns: tuple[str, ...]

    def rows(self, ticks: int) -> int:
        """Rows of a run that completed ``ticks`` ticks (row 0 included)."""
        return ticks // self.every + 1


@dataclass(frozen=True)
class Layout:
    """What is recorded: the groups, and per column its unit, component rate and dtype."""

    h: float
    groups: tuple[Group, ...]
    units: dict[str, str | None]
    rates_hz: dict[str, float]
    dtypes: dict[str, str]

    @classmethod
    def of(cls, plan: Any) -> Layout:
        every = getattr(plan, "record_every", {}) or {}
        typed = plan.record_dtypes  # Integer, Enumeration, Boolean columns keep their type
        by_rate: dict[int, list[str]] = {}
        units, rates, dtypes = {}, {}, {}
        for comp, var, full in plan.record:
            by_rate.setdefault(every.get(full, 1), []).append(full)
            cp = plan.components[comp]
            units[full] = cp.variables[var].unit
            rates[full] = 1.0 / (cp.period_ticks * plan.h)
            dtypes[full] = typed.get(full, "float64")
        groups = tuple(Group(m, tuple(cols)) for m, cols in sorted(by_rate.items())) or (
            Group(1, ()),)
        return cls(plan.h, groups, units, rates, dtypes)

    def every_s(self) -> dict[str, float]:
        return {c: g.every * self.h for g in self.groups for c in g.columns}

    def bytes_per_run(self, ticks: int) -> int:
        """Bytes of the raw log of a complete run (time column included)."""
        return sum(g.rows(ticks) * (len(g.columns) + 1) * 8 for g in self.groups)


class Sink(Protocol):
    """Where full chunks go. ``write`` may keep ``rows`` (then return a fresh buffer of the
    same shape) or copy it out (then return ``rows`` for reuse)."""

    def start(self, layout: Layout) -> None: ...

    def write(self, group: int, first_row: int, rows: np.ndarray) -> np.ndarray: ...

    def close(self) -> None: ...


class MemorySink:
    """Keeps every chunk in memory; :meth:`arrays` joins them per group."""

    def __init__(self) -> None:
        self.chunks: list[list[np.ndarray]] = []
        self.layout: Layout | None = None

    def start(self, layout: Layout) -> None:
        self.layout = layout
        self.chunks = [[] for _ in layout.groups]

    def write(self, group: int, first_row: int, rows: np.ndarray) -> np.ndarray:
        self.chunks[group].append(rows)
        return np.empty_like(rows)

    def close(self) -> None:
        pass

    def arrays(self) -> list[np.ndarray]:
        return [np.concatenate(c) if c else np.empty((0, len(g.columns)))
                for c, g in zip(self.chunks, self.layout.groups)]


class Recorder:
    """The chunk buffers of one run. The master calls :meth:`first` with the initial values,
    then per tick either the fast path of :meth:`single` or :meth:`tick`, and :meth:`finish`
    with the number of complete ticks.

    ``lock`` is held while a chunk goes to the sink, so the watchdog can write the last rows
    of a run whose main thread is stuck in a component (:meth:`flush_until`)."""

    def __init__(self, layout: Layout, slots: dict[tuple[str, str], int],
                 record: list[tuple[str, str, str]], sink: Sink):
        self.layout = layout
        self.sink = sink
        slot = {full: slots[(c, v)] for c, v, full in record}
        self.index = [np.array([slot[c] for c in g.columns], dtype=np.intp)
                      for g in layout.groups]
        self.bufs = []
        for g in layout.groups:
            width = max(1, len(g.columns))
            n = int(max(1, min(CHUNK_ROWS, CHUNK_BYTES // (8 * width))))
            self.bufs.append(np.empty((n, len(g.columns))))
        self.fill = [0] * len(layout.groups)
        self.flushed = [0] * len(layout.groups)  # rows already given to the sink
        self.limit = [min(FIRST_ROWS, len(b)) for b in self.bufs]  # rows of the next chunk
        self.since = [time.perf_counter()] * len(layout.groups)
        self.lock = threading.Lock()
        self.closed = False
        self.failed = False
        sink.start(layout)

    # -- called by the master ----------------------------------------------------------------
    def first(self, S: np.ndarray) -> None:
        for g in range(len(self.bufs)):
            S.take(self.index[g], out=self.bufs[g][0])
            self.fill[g] = 1

    def single(self) -> tuple[np.ndarray, np.ndarray, int] | None:
        """``(index, buffer, chunk rows)`` when there is one group of every tick: the master
        then copies row ``j`` itself and calls :meth:`flush` with ``j`` when ``j`` reaches the
        chunk rows, which it then reads again from :attr:`limit` (see Master.run)."""
        if len(self.bufs) == 1 and self.layout.groups[0].every == 1:
            return self.index[0], self.bufs[0], self.limit[0]
        return None

    def flush(self, group: int, n: int) -> np.ndarray:
        """Give the first ``n`` rows of ``group``'s chunk to the sink; returns the buffer to
        fill next. After a failed write (the error is raised once) nothing more is written."""
        with self.lock:
            buf = self.bufs[group]
            first = self.flushed[group]
            if self.failed:
                self.fill[group] = 0
                return buf
            try:
                new = self.sink.write(group, first, buf[:n] if n < len(buf) else buf)
            except Exception:
                self.failed = True
                raise
            if new.shape[0] != buf.shape[0]:
                new = np.empty_like(buf)
            self.bufs[group] = new
            self.flushed[group] = first + n
            self.fill[group] = 0
            now = time.perf_counter()
            rate = n / max(now - self.since[group], 1e-9)
            self.since[group] = now
            self.limit[group] = int(min(len(new), max(FIRST_ROWS, rate * CHUNK_WALL_S)))
            return new

    def tick(self, S: np.ndarray, ticks: int) -> None:
        """Record the rows due after ``ticks`` complete ticks (the general path)."""
        for g, grp in enumerate(self.layout.groups):
            if ticks % grp.every:
                continue
            j = self.fill[g]
            S.take(self.index[g], out=self.bufs[g][j])
            j += 1
            self.fill[g] = j
            if j >= self.limit[g]:
                self.flush(g, j)

    def finish(self, ticks: int) -> None:
        """Flush what the chunks hold of a run that completed ``ticks`` ticks; close the sink."""
        self.flush_until(ticks)
        with self.lock:
            if not self.closed:
                self.closed = True
                self.sink.close()

    def flush_until(self, ticks: int) -> None:
        """Flush the rows of the first ``ticks`` complete ticks that are still in the chunks
        (the fast path does not publish its fill count: it follows from the tick count)."""
        with self.lock:
            if self.closed:
                return
        for g, grp in enumerate(self.layout.groups):
            n = grp.rows(ticks) - self.flushed[g]
            if n > 0:
                self.flush(g, min(n, len(self.bufs[g])))


def frame(layout: Layout, arrays: list[np.ndarray]) -> Any:
    """The recorded rows as one DataFrame indexed by time ``t`` (groups joined on time, a
    slower column NaN between its rows), with ``attrs`` units, rates_hz and every_s."""
    import pandas as pd

    frames = []
    for g, data in zip(layout.groups, arrays):
        t = np.arange(len(data)) * g.every * layout.h  # t = k h from the integer tick k
        frames.append(pd.DataFrame(data, index=pd.Index(t, name="t"), columns=list(g.columns)))
    if not frames:
        df = pd.DataFrame(index=pd.Index([0.0], name="t"))
    else:
        df = frames[0]
        for other in frames[1:]:
            df = df.join(other, how="outer")
    typed = {c: d for c, d in layout.dtypes.items() if d != "float64" and c in df.columns
             and len(frames) == 1}
    if typed:  # one rate: Integer, Enumeration and Boolean columns keep their type
        df = df.astype(typed)
    df.attrs["units"] = dict(layout.units)
    df.attrs["rates_hz"] = dict(layout.rates_hz)
    df.attrs["every_s"] = layout.every_s()
    return df
