"""Simulation logs on disk, written chunk by chunk and read column by column.

Two formats, one interface:

- **Parquet** (``log.parquet``, the default): one row group per chunk the loop
  hands over, zstd-compressed with byte-stream-split encoding; the schema
  metadata holds every channel's unit and the scenario (its parameters as
  JSON), so the file explains itself without ``log.json``. Channels are stored
  as float32 by default (``precision="single"``: 7 significant digits, far
  finer than the encoders and the force sensor, and a third of the size) or as
  float64 (``"double"``, bit-exact). ``time`` is always float64.
- **CSV** (``log.csv``): the header row and 15 significant digits, as before.

:class:`LogWriter` appends blocks; :class:`LogReader` reads chosen columns,
row ranges and blocks without loading the whole file.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tendonarm.errors import LogFormatError, ParameterError

__all__ = ["FORMATS", "PRECISIONS", "LogReader", "LogWriter", "log_file"]

#: log formats and their file names
FORMATS = {"parquet": "log.parquet", "csv": "log.csv"}
#: Parquet channel precisions
PRECISIONS = {"single": np.float32, "double": np.float64}

_META_KEY = b"tendonarm"


def log_file(directory: str | Path) -> Path:
    """The log file of a run folder (``log.parquet`` or ``log.csv``).

    Raises
    ------
    LogFormatError
        If the folder does not exist or holds neither.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise LogFormatError(f"{directory} is not a folder written by `tendonarm simulate`")
    for name in FORMATS.values():
        if (directory / name).is_file():
            return directory / name
    raise LogFormatError(
        f"{directory} holds no log.parquet or log.csv; write one with `tendonarm simulate --out`"
    )


class LogWriter:
    """Append time-major blocks of channels to a log file.

    Parameters
    ----------
    path : Path
        The file to create (``.parquet`` or ``.csv`` decides the format).
    channels, units : sequence of str
        Column names and units, after ``time`` [s].
    scenario : dict
        The run's parameters (``SystemParams.to_dict()``), stored in the
        Parquet metadata.
    precision : {"single", "double"}
        Storage of the channels in Parquet (CSV always writes 15 digits).
    """

    def __init__(
        self,
        path: Path,
        channels: Sequence[str],
        units: Sequence[str],
        scenario: dict[str, Any],
        precision: str = "single",
    ):
        if precision not in PRECISIONS:
            raise ParameterError(f"precision must be 'single' or 'double', got {precision!r}")
        self.path = Path(path)
        self.channels = tuple(channels)
        self.rows = 0
        self._csv = self.path.suffix == ".csv"
        if self._csv:
            self._fh = open(self.path, "w", encoding="utf-8", newline="")
            self._fh.write(",".join(["time", *self.channels]) + "\n")
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._pa = pa
        self._dtype = PRECISIONS[precision]
        ftype = pa.float32() if precision == "single" else pa.float64()
        fields = [pa.field("time", pa.float64(), metadata={"unit": "s"})]
        fields += [
            pa.field(c, ftype, metadata={"unit": u}) for c, u in zip(channels, units, strict=True)
        ]
        meta = {"units": dict(zip(channels, units, strict=True)), "scenario": scenario}
        meta["precision"] = precision
        self._schema = pa.schema(fields, metadata={_META_KEY: json.dumps(meta).encode()})
        self._writer = pq.ParquetWriter(
            self.path,
            self._schema,
            compression="zstd",
            compression_level=1,
            use_dictionary=False,
            use_byte_stream_split=[c for c in self.channels],
            write_statistics=["time"],  # what windows are found by; the rest would cost time
        )

    def write(self, time: np.ndarray, data: np.ndarray) -> None:
        """Append ``time`` (n,) [s] and ``data`` (n, n_channels); one Parquet row group."""
        if time.size == 0:
            return
        if self._csv:
            block = np.column_stack([time, data])
            np.savetxt(self._fh, block, delimiter=",", fmt="%.15g")
        else:
            cols = [_arrow(self._pa, np.ascontiguousarray(time, dtype=np.float64))]
            # one contiguous copy per column (the block is row-major)
            cast = np.ascontiguousarray(data.T, dtype=self._dtype)
            cols += [_arrow(self._pa, cast[i]) for i in range(cast.shape[0])]
            table = self._pa.Table.from_arrays(cols, schema=self._schema)
            self._writer.write_table(table, row_group_size=time.size)
        self.rows += time.size

    def close(self) -> None:
        """Finish the file (the Parquet footer); safe to call twice."""
        if self._csv:
            if not self._fh.closed:
                self._fh.close()
        elif self._writer is not None:
            self._writer.close()
            self._writer = None


class LogReader:
    """Read a log file column by column, by time range, or block by block.

    Parameters
    ----------
    path : Path
        ``log.parquet`` or ``log.csv``.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.format = "csv" if self.path.suffix == ".csv" else "parquet"
        self.metadata: dict[str, Any] = {}
        try:
            if self.format == "parquet":
                import pyarrow.parquet as pq

                self._file = pq.ParquetFile(self.path)
                names = self._file.schema_arrow.names
                raw = (self._file.schema_arrow.metadata or {}).get(_META_KEY)
                self.metadata = json.loads(raw) if raw else {}
                self.n_rows = self._file.metadata.num_rows
            else:
                with open(self.path, encoding="utf-8") as fh:
                    names = fh.readline().strip().split(",")
                self.n_rows = None
        except (OSError, ValueError) as exc:
            raise LogFormatError(f"cannot read {self.path}: {exc}") from None
        if not names or names[0] != "time":
            raise LogFormatError(f"{self.path}: the first column must be 'time', got {names[:1]}")
        self.channels = tuple(names[1:])

    def _csv_table(self, columns: Sequence[str]):
        from pyarrow import csv

        opts = csv.ConvertOptions(include_columns=list(columns))
        return csv.read_csv(self.path, convert_options=opts)

    def columns(self, names: Sequence[str]) -> np.ndarray:
        """The named columns as float64, shape (n_rows, len(names))."""
        names = list(names)
        if self.format == "parquet":
            table = self._file.read(columns=names)
        else:
            table = self._csv_table(names)
        out = np.empty((table.num_rows, len(names)))
        for i, c in enumerate(names):
            out[:, i] = table.column(c).to_numpy()
        if self.n_rows is None:
            self.n_rows = table.num_rows
        return out

    def blocks(
        self, names: Sequence[str] | None = None
    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(time, data)`` block by block (row groups of Parquet, batches of CSV)."""
        names = list(self.channels if names is None else names)
        if self.format == "parquet":
            for g in range(self._file.num_row_groups):
                t = self._file.read_row_group(g, columns=["time", *names])
                yield _split(t, names)
        else:
            from pyarrow import csv

            opts = csv.ConvertOptions(include_columns=["time", *names])
            with csv.open_csv(self.path, convert_options=opts) as reader:
                for batch in reader:
                    yield _split(batch, names)

    def window(self, t0: float, t1: float | None) -> tuple[np.ndarray, np.ndarray]:
        """``(time, data)`` of the rows with ``t0 <= time < t1``, reading only what overlaps."""
        ts, ds = [], []
        if self.format == "parquet":
            md = self._file.metadata
            groups = []
            for g in range(md.num_row_groups):
                st = md.row_group(g).column(0).statistics
                if st is not None and st.has_min_max:
                    if st.max < t0 or (t1 is not None and st.min >= t1):
                        continue
                groups.append(g)
            it = (
                _split(self._file.read_row_group(g, columns=["time", *self.channels]), None)
                for g in groups
            )
        else:
            it = self.blocks()
        for t, d in it:
            m = t >= t0
            if t1 is not None:
                m &= t < t1
            ts.append(t[m])
            ds.append(d[m])
        if not ts:
            return np.zeros(0), np.zeros((0, len(self.channels)))
        return np.concatenate(ts), np.concatenate(ds)


def _arrow(pa, column: np.ndarray):
    """A pyarrow array on the memory of a contiguous float column (no copy).

    ``pa.array(numpy_array)`` would import pandas (to check for a Series), 40 MB
    and 0.15 s of start-up for nothing.
    """
    kind = pa.float32() if column.dtype == np.float32 else pa.float64()
    return pa.Array.from_buffers(kind, column.size, [None, pa.py_buffer(column)])


def _split(table, names) -> tuple[np.ndarray, np.ndarray]:
    names = [n for n in table.column_names if n != "time"] if names is None else names
    t = table.column("time").to_numpy()
    d = np.empty((t.size, len(names)))
    for i, c in enumerate(names):
        d[:, i] = table.column(c).to_numpy()
    return np.asarray(t, dtype=np.float64), d
