"""The results table: one row per (experiment, scenario, generator, parameters).

Columns and dtypes are declared once here. Error columns are 2-D norms over x and y
unless their name carries an axis (``zmp_rms_x_m``).
"""

from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

#: every column of the results table and its dtype, in order
COLUMNS: dict[str, str] = {
    "experiment": "string",
    "scenario": "string",
    "generator": "string",
    "params": "string",
    "status": "string",
    "error": "string",
    "preview_samples": "Int64",
    "preview_s": "float64",
    "n_samples": "Int64",
    "dt_s": "float64",
    "com_height_m": "float64",
    "zmp_rms_m": "float64",
    "zmp_max_m": "float64",
    "zmp_realized_rms_m": "float64",
    "zmp_realized_max_m": "float64",
    "zmp_claimed_rms_m": "float64",
    "zmp_claimed_max_m": "float64",
    "consistency_max_m": "float64",
    "com_rms_m": "float64",
    "com_max_m": "float64",
    "support_violation_max_m": "float64",
    "start_offset_m": "float64",
    "setup_ms": "float64",
    "compute_ms": "float64",
    "step_us_median": "float64",
    "step_us_p99": "float64",
    "step_us_max": "float64",
    "peak_rss_mb": "float64",
}
for _prefix in ("zmp", "zmp_realized", "zmp_claimed", "com"):
    for _axis in ("x", "y"):
        COLUMNS[f"{_prefix}_rms_{_axis}_m"] = "float64"
        COLUMNS[f"{_prefix}_max_{_axis}_m"] = "float64"
COLUMNS.update(
    {
        "extras": "string",
        "trajectory_file": "string",
        "zmpbench_version": "string",
        "machine": "string",
        "run_key": "string",
    }
)

#: columns that measure time, which differ between otherwise identical runs
TIMING_COLUMNS = (
    "setup_ms",
    "compute_ms",
    "step_us_median",
    "step_us_p99",
    "step_us_max",
    "peak_rss_mb",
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
    return pd.DataFrame({c: pd.Series(dtype=t) for c, t in COLUMNS.items()})


def to_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """A results table with every declared column (missing values as NA), in order."""
    frame = pd.DataFrame(rows)
    for column in COLUMNS:
        if column not in frame:
            frame[column] = pd.NA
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


def repair_results(path: str | Path) -> None:
    """Drop a torn last line (a run killed while appending), so appends stay aligned.

    Every row is appended whole, newline last; bytes after the last newline are a row
    that did not finish being written.
    """
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data.endswith(b"\n"):
            fh.truncate(data.rfind(b"\n") + 1)


def read_results(path: str | Path) -> pd.DataFrame:
    """Read a results CSV written by zmpbench (rows of every experiment).

    A torn last line is ignored, as are rows whose run key (the last column) did not
    survive whole.
    """
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return empty_frame()
    text = path.read_bytes()
    text = text[: text.rfind(b"\n") + 1]
    if not text.strip():
        return empty_frame()
    frame = pd.read_csv(io.BytesIO(text), dtype={c: t for c, t in COLUMNS.items() if t == "string"})
    if "run_key" in frame:
        frame = frame[frame["run_key"].map(_whole_key)]
    return to_frame(frame.to_dict("records"))


def _whole_key(key: object) -> bool:
    if not isinstance(key, str):
        return False
    try:
        value = json.loads(key)
    except json.JSONDecodeError:
        return False
    return isinstance(value, list) and len(value) == 5


def append_rows(path: str | Path, rows: list[dict[str, Any]]) -> None:
    """Append rows to a results CSV (header written once), flushed to disk."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = to_frame([row_values(r) for r in rows])
    new = not path.exists() or path.stat().st_size == 0
    with open(path, "a", newline="") as fh:
        frame.to_csv(fh, header=new, index=False)
        fh.flush()
        os.fsync(fh.fileno())


def write_results(path: str | Path, frame: pd.DataFrame) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    to_frame(frame.to_dict("records")).to_csv(tmp, index=False)
    tmp.replace(path)
