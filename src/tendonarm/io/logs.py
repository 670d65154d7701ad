"""Reading identification logs: a CSV file with a header row, validated line by line.

:func:`read_log` streams the file with the :mod:`csv` module into growing numpy
arrays (the file is never held in memory twice) and turns every problem into a
one-line :class:`~tendonarm.errors.LogFormatError` that names what is wrong, where
(line and column) and what to do. The command line prints it as ``error: ...``
and exits with code 2.

Checks, in order: readable text (not binary), not empty, a header row, data rows,
the requested columns present (the available ones are listed) and not
duplicated, every row as long as the header, every needed field a finite number,
time strictly increasing (no repeats), uniform sampling (or ``resample=True``),
at least :data:`MIN_SAMPLES` samples, angle and torque not constant. An angle
range beyond one turn, which suggests degrees, gives a warning.
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tendonarm.errors import LogFormatError
from tendonarm.io.atomic import atomic_file

__all__ = [
    "MIN_SAMPLES",
    "SAMPLING_RTOL",
    "Log",
    "check_uniform",
    "read_log",
    "resample_uniform",
    "uniform_excited_signals",
    "write_log",
]

#: Fewest samples an identification log may have.
MIN_SAMPLES = 50

#: Largest deviation of a time step from the median step, relative, for "uniform" sampling.
SAMPLING_RTOL = 0.01

_SNIFF_BYTES = 8192


@dataclass(frozen=True, eq=False)
class Log:
    """A validated log.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time [s], strictly increasing and uniform.
    q : ndarray, shape (N,)
        Joint angle [rad].
    tau : ndarray, shape (N,)
        External torque [Nm].
        (t, q, tau are read-only from :func:`read_log`: the estimators keep views
        of them instead of copies.)
    path : pathlib.Path
        The file read.
    columns : tuple of str
        The (time, angle, torque) column names used.
    header : tuple of str
        All column names of the file.
    resampled : bool
        True if the samples were interpolated onto a uniform grid.
    n_raw : int
        Number of data rows in the file.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    path: Path
    columns: tuple[str, str, str]
    header: tuple[str, ...] = ()
    resampled: bool = False
    n_raw: int = 0

    @property
    def T(self) -> float:
        """Sample time [s] (mean step)."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.t.size)


# --------------------------------------------------------------------------- sampling


def check_uniform(t: Any, rtol: float = SAMPLING_RTOL, *, what: str = "the log") -> float:
    """Check that ``t`` is strictly increasing and uniformly sampled; return the step.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time stamps [s], N >= 2.
    rtol : float
        Allowed deviation of any step from the median step, relative.
    what : str
        Name used in the messages.

    Returns
    -------
    float
        The sample time ``(t[-1] - t[0]) / (N - 1)`` [s].

    Raises
    ------
    LogFormatError
        Naming the first decreasing or repeated time stamp, or the spread of the
        steps of an irregular log (and suggesting ``resample``).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise LogFormatError(f"{what} needs at least 2 time stamps, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise LogFormatError(f"{what}: time contains NaN or inf")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        if dt[i] == 0:
            raise LogFormatError(
                f"{what}: time {t[i]:.9g} s repeats at samples {i} and {i + 1}; "
                "remove the duplicate samples"
            )
        raise LogFormatError(
            f"{what}: time is not increasing at sample {i + 1} ({t[i + 1]:.9g} s after "
            f"{t[i]:.9g} s); sort the log by time"
        )
    lo, hi = float(dt.min()), float(dt.max())
    med = float(np.median(dt, overwrite_input=True))  # dt is ours: no sorted copy
    if (hi - med) > rtol * med or (med - lo) > rtol * med:
        raise LogFormatError(
            f"{what}: sampling is irregular, time steps range from {lo * 1e3:.4g} to "
            f"{hi * 1e3:.4g} ms (median {med * 1e3:.4g} ms); resample it onto a uniform "
            "grid (--resample / resample=True)"
        )
    return float((t[-1] - t[0]) / (t.size - 1))


def resample_uniform(t: Any, *signals: Any) -> tuple[np.ndarray, ...]:
    """Linear interpolation of ``signals`` onto a uniform grid at the median time step.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing time stamps [s].
    *signals : array_like, shape (N,)

    Returns
    -------
    tuple of ndarray
        ``(t_uniform, s1_uniform, ...)``; the grid starts at ``t[0]`` and ends at
        or before ``t[-1]``.
    """
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    if np.any(dt <= 0):
        check_uniform(t, rtol=math.inf)  # raises with the row of the problem
    step = float(np.median(dt))
    n = math.floor((t[-1] - t[0]) / step + 1e-9) + 1
    tu = t[0] + step * np.arange(n)
    return (tu, *(np.interp(tu, t, np.asarray(s, dtype=float)) for s in signals))


# --------------------------------------------------------------------------- reading


def _sniff_text(path: Path) -> str:
    """Return the encoding to read ``path`` with, or raise for binary or unreadable files."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(_SNIFF_BYTES)
    except FileNotFoundError:
        raise LogFormatError(f"log file {path} does not exist") from None
    except IsADirectoryError:
        raise LogFormatError(f"{path} is a folder, not a log file") from None
    except OSError as exc:
        raise LogFormatError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not head:
        raise LogFormatError(
            f"{path} is empty; expected a CSV file with a header row such as 'time,theta,tau_ext'"
        )
    if head[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise LogFormatError(
            f"{path} is UTF-16 encoded; save it as a UTF-8 (or ASCII) CSV file with a header row"
        )
    if b"\x00" in head:
        where = head.index(b"\x00")
        raise LogFormatError(
            f"{path} is not a text CSV file (binary data at byte {where}); "
            "export the log as CSV with a header row"
        )
    try:
        head.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not merely a character cut at the buffer's end
            raise LogFormatError(
                f"{path} is not a UTF-8 text CSV file (undecodable byte at {exc.start}); "
                "export the log as CSV with a header row"
            ) from None
    return "utf-8-sig"


def _parse(text: str, line: int, column: str, path: Path) -> float:
    try:
        v = float(text)
    except ValueError:
        if not text.strip():
            raise LogFormatError(f"{path}: line {line}, column '{column}' is empty") from None
        shown = text if len(text) <= 20 else text[:17] + "..."
        hint = ""
        try:
            float(text.replace(",", "."))
            hint = "; use '.' as the decimal separator"
        except ValueError:
            pass
        raise LogFormatError(
            f"{path}: line {line}, column '{column}': {shown!r} is not a number{hint}"
        ) from None
    if not math.isfinite(v):
        raise LogFormatError(
            f"{path}: line {line}, column '{column}' is {text.strip()!r} (not finite); "
            "remove or repair that sample"
        )
    return v


def _read_header(fh, path: Path) -> tuple[list[str], str, int]:
    """The header row after blank and '#' comment lines: (names, delimiter, its line number).

    Reads ``fh`` up to and including the header, so that the data rows follow.
    """
    header_line = None
    line_no = 0
    for raw in fh:
        line_no += 1
        if raw.strip() and not raw.lstrip().startswith("#"):
            header_line = raw
            break
    if header_line is None:
        raise LogFormatError(f"{path} has no header row (only blank or comment lines)")
    try:
        dialect = csv.Sniffer().sniff(header_line, delimiters=",;\t")
        delimiter = dialect.delimiter
    except csv.Error:
        delimiter = ","
    header = [h.strip() for h in next(csv.reader([header_line], delimiter=delimiter))]
    if len(header) < 3:
        shown = header_line.strip()
        shown = shown if len(shown) <= 40 else shown[:37] + "..."
        raise LogFormatError(
            f"{path} does not look like a CSV log: its header {shown!r} has "
            f"{len(header)} column(s), at least 3 (time, angle, torque) separated by "
            "commas are needed"
        )
    return header, delimiter, line_no


def _column_indices(header: list[str], names: dict[str, str], path: Path) -> tuple[int, int, int]:
    """Positions of the time, angle and torque columns, each present once and distinct."""
    index: dict[str, int] = {}
    for role, name in names.items():
        hits = [i for i, h in enumerate(header) if h == name]
        if not hits:
            shown = ", ".join(repr(h) for h in header if h) or "(none)"
            option = {"time": "--time", "angle": "--angle", "torque": "--torque"}[role]
            raise LogFormatError(
                f"{path}: column {name!r} ({role}) not found; available columns: "
                f"{shown}; choose one with {option}"
            )
        if len(hits) > 1:
            raise LogFormatError(
                f"{path}: column {name!r} appears {len(hits)} times in the header "
                f"(columns {', '.join(str(i + 1) for i in hits)}); rename the duplicates"
            )
        index[role] = hits[0]
    if len(set(index.values())) < 3:
        raise LogFormatError(
            f"{path}: time, angle and torque must be three different columns, got "
            f"{names['time']!r}, {names['angle']!r}, {names['torque']!r}"
        )
    return index["time"], index["angle"], index["torque"]


def _stream_rows(
    fh, path: Path, delimiter: str, width: int, line_no: int, indices, names: dict[str, str]
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], int]:
    """Parse the data rows of ``fh`` one by one into three growing arrays.

    Returns the arrays (time, angle, torque), each of shape (n,), and the number
    n of samples. ``line_no`` is the header's line in the file. The arrays grow
    and finally shrink in place (``ndarray.resize``, a ``realloc``: a large one is
    remapped, not copied), so the log is never held twice.
    """
    i_t, i_q, i_tau = indices
    time, angle, torque = names["time"], names["angle"], names["torque"]
    cap = 4096
    t_col, q_col, tau_col = np.empty(cap), np.empty(cap), np.empty(cap)
    n = 0
    reader = csv.reader(fh, delimiter=delimiter)
    prev_t = -math.inf
    for row in reader:
        line = line_no + reader.line_num  # file line of this row (header at line_no)
        if not row or (len(row) == 1 and not row[0].strip()):
            continue  # blank line
        if len(row) != width:
            raise LogFormatError(
                f"{path}: line {line} has {len(row)} fields but the header has {width}; "
                "every row needs one value per column"
            )
        tv = _parse(row[i_t], line, time, path)
        qv = _parse(row[i_q], line, angle, path)
        fv = _parse(row[i_tau], line, torque, path)
        if tv <= prev_t:
            if tv == prev_t:
                raise LogFormatError(
                    f"{path}: time {tv:.9g} s repeats at line {line}; remove duplicate samples"
                )
            raise LogFormatError(
                f"{path}: time decreases at line {line} ({tv:.9g} s after {prev_t:.9g} s); "
                "sort the log by time"
            )
        prev_t = tv
        if n == cap:  # grow geometrically: amortized O(1) per row
            cap *= 2
            for col in (t_col, q_col, tau_col):
                col.resize(cap, refcheck=False)  # no views of them exist
        t_col[n] = tv
        q_col[n] = qv
        tau_col[n] = fv
        n += 1
    for col in (t_col, q_col, tau_col):
        col.resize(n, refcheck=False)
    return (t_col, q_col, tau_col), n


def uniform_excited_signals(
    t: np.ndarray,
    q: np.ndarray,
    tau: np.ndarray,
    path: Path | str,
    names: tuple[str, str],
    *,
    degrees: bool,
    resample: bool,
    rtol: float,
    kind: str = "column",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """The checks every identification log passes, CSV file or simulate folder.

    Parameters
    ----------
    t, q, tau : ndarray, shape (n,)
        Time [s], angle (degrees if ``degrees``), torque [Nm].
    path : Path or str
        Named in the messages.
    names : tuple of str
        The angle's and the torque's column (or channel) names.
    degrees, resample, rtol
        As in :func:`read_log`.
    kind : str
        "column" or "channel", for the messages.

    Returns
    -------
    t, q, tau : ndarray
        Uniformly sampled (resampled if allowed and needed), q in radians.
    resampled : bool

    Raises
    ------
    LogFormatError
        Irregular sampling without ``resample``, or a constant angle or torque.
    """
    if degrees:
        q = np.deg2rad(q)
    resampled = False
    try:
        check_uniform(t, rtol, what=str(path))
    except LogFormatError:
        if not resample:
            raise
        t, q, tau = resample_uniform(t, q, tau)
        resampled = True
    for name, x, unit in ((names[0], q, "rad"), (names[1], tau, "Nm")):
        if float(np.ptp(x)) == 0.0:
            raise LogFormatError(
                f"{path}: {kind} {name!r} is constant ({x[0]:.6g} {unit}): no excitation, "
                "Ke and De cannot be identified from it"
            )
    return t, q, tau, resampled


def _checked_signals(
    cols: tuple[np.ndarray, np.ndarray, np.ndarray],
    n: int,
    path: Path,
    names: dict[str, str],
    degrees: bool,
    resample: bool,
    rtol: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """(t, q [rad], tau, resampled) from the parsed rows, after the whole-log checks.

    Enough samples, uniform sampling (or resampled), angle and torque not constant;
    an angle beyond one turn warns (attributed to the caller of :func:`read_log`).
    """
    angle, torque = names["angle"], names["torque"]
    if n == 0:
        raise LogFormatError(f"{path} has a header row but no data rows")
    if n < MIN_SAMPLES:
        raise LogFormatError(
            f"{path} has only {n} samples; at least {MIN_SAMPLES} are needed to identify Ke and De"
        )
    t, q, tau = cols
    t, q, tau, resampled = uniform_excited_signals(
        t, q, tau, path, (angle, torque), degrees=degrees, resample=resample, rtol=rtol
    )
    span = float(np.ptp(q))
    largest = float(np.max(np.abs(q)))
    if not degrees and max(span, largest) > 2.0 * math.pi:
        warnings.warn(
            f"{path}: the angle column {angle!r} reaches {largest:.3g} rad and spans "
            f"{span:.3g} rad (beyond one turn); if it is in degrees, pass --degrees "
            "(degrees=True)",
            UserWarning,
            stacklevel=3,  # read_log's caller (this is called from read_log)
        )
    return t, q, tau, resampled


def read_log(
    path: str | Path,
    time: str = "time",
    angle: str = "theta",
    torque: str = "tau_ext",
    *,
    degrees: bool = False,
    resample: bool = False,
    rtol: float = SAMPLING_RTOL,
) -> Log:
    """Read and validate a CSV log with a header row.

    Parameters
    ----------
    path : str or Path
        The CSV file (comma, semicolon or tab separated; '#' comment lines before
        the header are skipped).
    time, angle, torque : str
        Column names of the time [s], joint angle [rad] and external torque [Nm];
        other columns are ignored.
    degrees : bool
        The angle column is in degrees; it is converted to radians.
    resample : bool
        Interpolate an irregularly sampled log linearly onto a uniform grid at its
        median time step instead of rejecting it.
    rtol : float
        Tolerance of the uniform-sampling check (relative to the median step).

    Returns
    -------
    Log

    Raises
    ------
    LogFormatError
        One line naming the problem and what to do.

    Warns
    -----
    UserWarning
        If the angle spans more than one turn (2 pi), which suggests degrees.

    See Also
    --------
    tendonarm.ident.identify_contact : Identify the contact in the log.
    tendonarm.load : A ``tendonarm simulate`` output folder.
    """
    path = Path(path)
    encoding = _sniff_text(path)
    names = {"time": time, "angle": angle, "torque": torque}
    with open(path, newline="", encoding=encoding, errors="replace") as fh:
        header, delimiter, line_no = _read_header(fh, path)
        indices = _column_indices(header, names, path)
        cols, n = _stream_rows(fh, path, delimiter, len(header), line_no, indices, names)
    t, q, tau, resampled = _checked_signals(cols, n, path, names, degrees, resample, rtol)
    for a in (t, q, tau):  # a validated log stays as read: the estimators keep views of it
        a.flags.writeable = False
    return Log(
        t=t,
        q=q,
        tau=tau,
        path=path,
        columns=(time, angle, torque),
        header=tuple(header),
        resampled=resampled,
        n_raw=n,
    )


def write_log(
    path: str | Path,
    t: Any,
    q: Any,
    tau: Any,
    columns: tuple[str, str, str] = ("time", "theta", "tau_ext"),
) -> None:
    """Write a log (t [s], q [rad], tau [Nm]) as CSV with a header row, atomically.

    Parameters
    ----------
    path : str or Path
    t, q, tau : array_like, shape (N,)
    columns : tuple of str
        Header names.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if not (t.shape == q.shape == tau.shape and t.ndim == 1):
        raise LogFormatError(
            f"t, q, tau must be 1-D of equal length, got {t.shape}, {q.shape}, {tau.shape}"
        )
    with atomic_file(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for row in zip(t, q, tau, strict=True):
            w.writerow([repr(float(v)) for v in row])
