"""The results table and the file that holds it.

One row per (experiment, scenario, generator, parameters, zmpbench version): the run
key. Columns and dtypes are declared once, in :mod:`zmpbench.columns` (:data:`COLUMNS`).
Error columns are 2-D norms over x and y unless their name carries an axis
(``zmp_rms_x_m``).

:class:`ResultsStore` alone knows the file: rows are appended (and flushed) the moment a
run finishes, so an interrupted run loses nothing; a torn last line (a process killed
while appending) is ignored and repaired; the newest row of a key wins, and
:meth:`ResultsStore.compact` rewrites the file atomically with that row only, so the
file does not grow with reruns; a file whose header is not today's columns is migrated
by column name, never read out of alignment.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from filelock import FileLock, Timeout

from zmpbench.errors import ResultsError

if TYPE_CHECKING:  # pandas is imported where a table is built: a run's worker needs none
    import pandas as pd

from zmpbench.columns import (  # noqa: F401 (declared there, read through here)
    ACCURACY_COLUMNS,
    COLUMNS,
    DIVERGED_M,
    SETTING_COLUMNS,
    SOLVER_TOLERANCE_M,
    TIMING_COLUMNS,
)


def params_json(params: dict[str, Any]) -> str:
    """Canonical JSON of generator parameters (sorted keys), as stored in ``params``."""
    return json.dumps(params, sort_keys=True, default=_json_default)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def run_key(experiment: str, scenario: str, generator: str, params: dict, version: str) -> str:
    """The key a finished row is known by when a run resumes."""
    return json.dumps([experiment, scenario, generator, params_json(params), version])


def empty_frame() -> pd.DataFrame:
    import pandas as pd

    return pd.DataFrame({c: pd.Series(dtype=t) for c, t in COLUMNS.items()})


def to_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """A results table with every declared column (missing values as NA), in order."""
    import pandas as pd

    frame = pd.DataFrame(rows)
    missing = [c for c in COLUMNS if c not in frame]
    if missing:  # at once: one column at a time fragments the frame
        frame = pd.concat([frame, pd.DataFrame(pd.NA, frame.index, missing, dtype=object)], axis=1)
    frame = frame[list(COLUMNS)]
    for column, dtype in COLUMNS.items():
        if dtype == "float64":
            frame[column] = pd.to_numeric(frame[column], errors="coerce").astype("float64")
        else:
            frame[column] = frame[column].astype(dtype)
    return frame


def row_values(row: dict[str, Any]) -> dict[str, Any]:
    """A row with NaN for missing floats, JSON for dicts: ready for ``to_frame``."""
    out = {}
    for key, value in row.items():
        if isinstance(value, dict):
            value = json.dumps(value, sort_keys=True, default=_json_default)
        elif isinstance(value, float) and not math.isfinite(value):
            value = float("nan")
        out[key] = value
    return out


def _cell(value: Any, dtype: str) -> str | None:
    """One value as ``to_frame`` would convert it to ``dtype`` (None: missing)."""
    missing = value is None or type(value).__name__ == "NAType"  # pandas.NA
    if missing or (isinstance(value, float) and math.isnan(value)):
        return None
    if dtype == "float64":
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                return None  # to_numeric(errors="coerce")
        number = float(value)
        return None if math.isnan(number) else repr(number)
    if dtype == "Int64":
        if float(value) != int(value):
            raise ValueError(f"{value!r} is not an integer")
        return str(int(value))
    return str(value)


def csv_line(row: dict[str, Any]) -> str:
    """One row (:func:`row_values`) as the CSV line ``to_frame([row]).to_csv()`` writes:
    every declared column in order, missing values empty, floats at full precision."""
    buffer = io.StringIO()
    cells = [_cell(row.get(c), t) for c, t in COLUMNS.items()]
    csv.writer(buffer, lineterminator="\n").writerow(["" if c is None else c for c in cells])
    return buffer.getvalue()


def _whole_key(key: object) -> bool:
    if not isinstance(key, str):
        return False
    try:
        value = json.loads(key)
    except json.JSONDecodeError:
        return False
    return isinstance(value, list) and len(value) == 5


class ResultsStore:
    """The results CSV of one output folder (``reports/results.csv``, say).

    ``read`` gives every row as written, ``latest`` the newest row of each run key (what
    reports use), ``done_keys`` the keys measured on a machine (what a run resumes);
    ``append`` adds finished rows durably, ``compact`` keeps only the newest row per key.
    ``lock`` keeps two runs from writing the same file at once.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.path)!r})"

    # -- reading -------------------------------------------------------------------------
    def read(self) -> pd.DataFrame:
        """Every row in the file, with today's columns (a torn last line is ignored, as are
        rows whose run key, the last column, did not survive whole).

        Raises ResultsError if the file is not a zmpbench results table.
        """
        import pandas as pd

        if not self.path.exists() or self.path.stat().st_size == 0:
            return empty_frame()
        text = self.path.read_bytes()
        text = text[: text.rfind(b"\n") + 1]
        if not text.strip():
            return empty_frame()
        try:
            frame = pd.read_csv(
                io.BytesIO(text), dtype={c: t for c, t in COLUMNS.items() if t == "string"}
            )
        except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
            reason = " ".join(str(exc).split())  # pandas' messages may span lines
            raise ResultsError(f"{self.path}: not a readable results CSV ({reason})") from None
        self._check_columns(list(frame.columns))
        frame = frame[frame["run_key"].map(_whole_key)]
        return to_frame(frame.to_dict("records"))

    def _check_columns(self, columns: list[str]) -> None:
        needed = {"experiment", "scenario", "generator", "params", "status", "run_key"}
        missing = sorted(needed - set(columns))
        if missing:
            raise ResultsError(
                f"{self.path}: not a zmpbench results table (no column "
                f"{', '.join(missing)}); pass a results.csv written by `zmpbench run`"
            )
        unknown = [c for c in columns if c not in COLUMNS]
        if unknown:
            raise ResultsError(
                f"{self.path}: columns {', '.join(unknown)} are not in this zmpbench's "
                "results table (written by a newer version?); upgrade zmpbench or use "
                "another --out"
            )

    def latest(self) -> pd.DataFrame:
        """The newest row of each run key: the table reports are built from."""
        return self.read().drop_duplicates("run_key", keep="last").reset_index(drop=True)

    def done_keys(self, machine: str) -> set[str]:
        """Run keys with a row measured on ``machine`` (a machine id). A ``skipped`` row
        measured nothing (an optional package was missing), so it is not done: once the
        package is installed, the next run measures it."""
        rows = self.read()
        done = (rows["machine"] == machine) & (rows["status"] != "skipped")
        return set(rows.loc[done, "run_key"].dropna())

    # -- writing -------------------------------------------------------------------------
    def lock(self) -> FileLock:
        """An exclusive lock on the file for one run; entering it raises ResultsError at
        once if another run holds it."""
        return _Lock(self.path)

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        """Append finished rows, flushed to disk before returning.

        A torn last line is dropped first, and a file written with other columns is
        migrated to today's, so appended rows always line up with the header. Each row
        costs the same whatever the file's length: only the header line and the last
        byte are read (:func:`csv_line` formats the row as ``to_csv`` of its table would).
        """
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair()
        lines = [csv_line(row_values(r)) for r in rows]
        new = not self.path.exists() or self.path.stat().st_size == 0
        if not new:
            header = self._header()
            if header != list(COLUMNS):
                self._check_columns(header)
                self.write(self.read())
        with open(self.path, "a", newline="") as fh:
            if new:
                fh.write(",".join(COLUMNS) + "\n")
            fh.writelines(lines)
            fh.flush()
            os.fsync(fh.fileno())

    def write(self, frame: pd.DataFrame) -> None:
        """Replace the file with ``frame``, atomically (a crash leaves the old file)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", newline="") as fh:
            to_frame(frame.to_dict("records")).to_csv(fh, index=False)
            fh.flush()
            os.fsync(fh.fileno())
        tmp.replace(self.path)

    def compact(self) -> int:
        """Keep only the newest row of each run key; returns how many rows were dropped."""
        if not self.path.exists():
            return 0
        rows = self.read()
        latest = rows.drop_duplicates("run_key", keep="last")
        if len(latest) != len(rows) or self._header() != list(COLUMNS):
            self.write(latest)
        return len(rows) - len(latest)

    def _header(self) -> list[str]:
        with open(self.path, newline="") as fh:
            return next(csv.reader(fh), [])

    def _repair(self) -> None:
        """Drop a torn last line (every row is appended whole, newline last)."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return
        with open(self.path, "rb+") as fh:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) == b"\n":
                return
            fh.seek(0)
            data = fh.read()
            fh.truncate(data.rfind(b"\n") + 1)


class _Lock:
    """``filelock`` on RESULTS.lock, refused at once (with the holder's folder named)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = FileLock(str(path) + ".lock", timeout=0)

    def __enter__(self) -> _Lock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._lock.acquire()
        except Timeout:
            raise ResultsError(
                f"another zmpbench run is writing {self.path}; wait for it to finish or "
                "give this run another --out"
            ) from None
        return self

    def __exit__(self, *exc: object) -> None:
        self._lock.release()
