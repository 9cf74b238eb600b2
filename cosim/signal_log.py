"""The signals of a run on disk while it runs: an append log, converted to Parquet at the end.

While a run goes, each recording group ``g`` (see :mod:`cosim.recorder`) appends its full
chunks to ``signals.<g>.log`` in the run folder: raw little-endian float64 rows, one value per
column, no header; ``signals.log.json`` says what the columns are. A run that is killed or
crashes keeps every chunk written before (the operating system holds the written pages even
if the process dies); :func:`read_logs` reads whatever whole rows a log holds. At the end of a
run :func:`to_parquet` converts each log into ``signals.parquet`` (the finest group) or
``signals_<every>.parquet`` in blocks of rows (bounded memory) and removes the logs.

A write that fails (disk full, file size limit) raises :class:`RecordError`; the log is cut
back to its last whole row, so what was written stays readable.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ExocosimError
from .recorder import Layout
from .units import format_bytes

HEADER = "signals.log.json"
META_KEY = b"exocosim"
#: rows per block when converting a log to Parquet
BLOCK_ROWS = 65536


class RecordError(ExocosimError, OSError):
    """Writing the results of a run failed (disk full, file too large, folder gone)."""


def log_name(group: int) -> str:
    return f"signals.{group}.log"


def parquet_name(group: int, every_ms: float) -> str:
    """``signals.parquet`` for the first (finest) group, ``signals_10ms.parquet`` after."""
    if group == 0:
        return "signals.parquet"
    return f"signals_{every_ms:g}ms.parquet"


class LogSink:
    """Appends full chunks to the run folder's logs (one per group)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.fds: list[int] = []
        self.rows: list[int] = []
        self.layout: Layout | None = None

    def start(self, layout: Layout) -> None:
        self.layout = layout
        header = {"version": 1, "h": layout.h, "units": layout.units,
                  "rates_hz": layout.rates_hz, "dtypes": layout.dtypes,
                  "groups": [{"every": g.every, "columns": list(g.columns),
                              "file": log_name(i)} for i, g in enumerate(layout.groups)]}
        try:
            (self.folder / HEADER).write_text(json.dumps(header))
            for i in range(len(layout.groups)):
                self.fds.append(os.open(self.folder / log_name(i),
                                        os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND,
                                        0o644))
                self.rows.append(0)
        except OSError as exc:
            self.close()
            raise RecordError(f"cannot write the signals into {self.folder}: {exc}") from None

    def write(self, group: int, first_row: int, rows: np.ndarray) -> np.ndarray:
        fd = self.fds[group]
        g = self.layout.groups[group]
        t = np.arange(first_row, first_row + len(rows)) * g.every * self.layout.h  # t = k h
        block = np.column_stack([t, rows]) if rows.shape[1] else t[:, None]
        data = memoryview(np.ascontiguousarray(block, dtype="<f8")).cast("B")
        done = 0
        try:
            while done < len(data):
                done += os.write(fd, data[done:])
        except OSError as exc:
            width = 8 * block.shape[1]
            kept = self.rows[group] + done // width
            try:
                os.ftruncate(fd, kept * width)
            except OSError:
                pass
            self.rows[group] = kept
            t_kept = (kept - 1) * g.every * self.layout.h
            raise RecordError(
                f"writing the signals failed: {exc.strerror or exc} ({log_name(group)} in "
                f"{self.folder}); the {kept} rows up to t = {t_kept:.6g} s are kept there"
            ) from None
        self.rows[group] += len(rows)
        return rows

    def close(self) -> None:
        for fd in self.fds:
            try:
                os.close(fd)
            except OSError:
                pass
        self.fds = []


def read_header(folder: Path) -> dict | None:
    path = folder / HEADER
    if not path.exists():
        return None
    return json.loads(path.read_text())


def read_logs(folder: Path, header: dict) -> list[tuple[dict, np.ndarray]]:
    """Per group: its header entry and the whole rows its log holds, ``(t, columns...)``."""
    out = []
    for g in header["groups"]:
        width = len(g["columns"]) + 1
        path = folder / g["file"]
        raw = np.fromfile(path, dtype="<f8") if path.exists() else np.empty(0)
        n = len(raw) // width
        out.append((g, raw[:n * width].reshape(n, width)))
    return out


def to_parquet(folder: Path, header: dict, *, remove_logs: bool = True) -> list[Path]:
    """Convert the logs of ``folder`` into Parquet files, block by block; returns them. On a
    failure the partial Parquet file is removed and the logs stay (RecordError)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    written = []
    for i, g in enumerate(header["groups"]):
        every_ms = g["every"] * header["h"] * 1e3
        target = folder / parquet_name(i, every_ms)
        width = len(g["columns"]) + 1
        path = folder / g["file"]
        n = path.stat().st_size // (8 * width) if path.exists() else 0
        raw = (np.memmap(path, dtype="<f8", mode="r", shape=(n, width)) if n
               else np.empty((0, width)))
        meta = json.dumps({"units": {c: header["units"].get(c) for c in g["columns"]},
                           "rates_hz": {c: header["rates_hz"].get(c) for c in g["columns"]},
                           "every_s": g["every"] * header["h"]}).encode()
        schema = pa.schema([("t", pa.float64())] + [
            (c, pa.from_numpy_dtype(np.dtype(header["dtypes"].get(c, "float64"))))
            for c in g["columns"]], metadata={META_KEY: meta, **_pandas_meta(g["columns"])})
        try:
            with pq.ParquetWriter(target, schema) as writer:
                for a in range(0, max(n, 1), BLOCK_ROWS):
                    block = np.asarray(raw[a:a + BLOCK_ROWS])
                    arrays = [pa.array(block[:, 0])] + [
                        pa.array(_cast(block[:, j + 1], schema.field(j + 1).type))
                        for j in range(len(g["columns"]))]
                    writer.write_table(pa.Table.from_arrays(arrays, schema=schema))
        except OSError as exc:
            target.unlink(missing_ok=True)
            raise RecordError(f"converting the signals to Parquet failed: {exc}; the signals "
                              f"stay in the raw log {path} ({format_bytes(path.stat().st_size)}"
                              "), which exocosim.load reads") from None
        finally:
            del raw
        written.append(target)
    if remove_logs:
        for g in header["groups"]:
            (folder / g["file"]).unlink(missing_ok=True)
        (folder / HEADER).unlink(missing_ok=True)
    return written


def _cast(values: np.ndarray, typ: Any) -> np.ndarray:
    import pyarrow as pa

    if typ == pa.float64() or not np.isfinite(values).all():
        return values
    return values.astype(typ.to_pandas_dtype())


def _pandas_meta(columns: list[str]) -> dict[bytes, bytes]:
    """pandas metadata so that ``to_pandas`` makes ``t`` the index."""
    cols = [{"name": "t", "field_name": "t", "pandas_type": "float64", "numpy_type": "float64",
             "metadata": None}] + [
        {"name": c, "field_name": c, "pandas_type": "float64", "numpy_type": "float64",
         "metadata": None} for c in columns]
    meta = {"index_columns": ["t"], "column_indexes": [], "columns": cols,
            "creator": {"library": "exocosim"}, "pandas_version": "2"}
    return {b"pandas": json.dumps(meta).encode()}
