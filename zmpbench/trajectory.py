"""The one result type of a generator run, and the files a run's trajectory is saved in.

Two files: :func:`save_trajectory` writes the whole trajectory (every state, float64:
megabytes for a long walk, kept out of the repository), :func:`save_extract` the part of
it a report reads (a few kilobytes, committed next to the results). An extract keeps the
reference ZMP, the CoM positions and the claimed ZMP (the CoM accelerations instead,
where a generator claims no ZMP, so that its model ZMP can be computed) at chosen samples:
the samples it marks *exact* as float64, bit for bit; the others rounded to
:data:`EXTRACT_QUANTUM`. :func:`load_trajectory` reads both files into the same arrays;
between the samples an extract keeps, values are linear interpolations (what a line plot
draws between them anyway), and its masks ``kept`` and ``exact`` say which samples are
stored and which are stored exactly. Both files are .npz archives; extracts are written
byte for byte the same for the same data.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: what an extract file declares itself to be (its ``meta["format"]``)
EXTRACT_FORMAT = "zmpbench-extract-1"
#: the grid [m, m/s^2] an extract rounds the samples it does not mark exact to
EXTRACT_QUANTUM = 1e-7
#: values beyond this [m] are a diverged run's: stored exactly, not rounded
EXTRACT_LIMIT_M = 1e6
#: the date stamped on every member of an extract archive (zip needs one; a fixed one
#: makes the file a function of its data)
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass
class Trajectory:
    """What one run of a generator on one reference produced.

    t : (n,) sample times [s].
    com : (n, 3, 2) CoM states [c, c', c''] per axis [m, m/s, m/s^2], NaN where not reached.
    zmp_claimed : (n, 2) the generator's own desired ZMP [m], or None if it has none.
    preview_samples : future reference samples the generator saw at each tick
        (n - 1 for an offline generator, which receives the whole reference).
    setup_s : time spent in setup (gains, factorisations) [s]; for an offline generator
        also the whole solve.
    step_s : (n,) time of each online call [s], or None for an offline generator.
    status : "ok", "failed", or "skipped" (an optional dependency is missing);
        error : the failure's or skip's message ("" when ok).
    extras : method-specific data (solver statuses, warnings, ...), JSON-serialisable.
    import_s : time [s] of the first import in this process of the generator's optional
        packages (``import_dependencies``, timed apart from ``setup_s``); NaN if not reached.
    driver_s : the driver's own time over the ticks [s], everything but the generator's
        calls: the open-loop runner's tick loop (each tick's window, inputs, checks and
        stores), the closed loop's (its pattern's, then the plant, projection, stabilizer,
        measured state and checks); None offline (no ticks) or where not measured.
    """

    generator: str
    params: dict[str, Any]
    scenario: str
    t: np.ndarray
    com: np.ndarray
    zmp_claimed: np.ndarray | None
    preview_samples: int
    setup_s: float
    step_s: np.ndarray | None
    status: str = "ok"
    error: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    import_s: float = float("nan")
    driver_s: float | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def save_trajectory(
    path: str | Path,
    traj: Trajectory,
    zmp_ref: np.ndarray,
    meta: dict[str, Any],
    series: dict[str, np.ndarray] | None = None,
) -> Path:
    """Save the whole trajectory (times, reference, CoM states, claimed ZMP and ``meta``:
    generator, params, scenario, extras) to a compressed .npz at ``path``.

    series : further (n, 2) series of the run by name (e.g. the multibody ZMP of a run on a
    robot, ``zmp_multibody``), kept in its extract too and loaded under their names.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    series = series or {}
    meta = {**meta, "series": sorted(series)} if series else meta
    np.savez_compressed(
        path,
        t=traj.t,
        zmp_ref=zmp_ref,
        com=traj.com,
        zmp_claimed=traj.zmp_claimed if traj.zmp_claimed is not None else np.zeros((0, 2)),
        meta=json.dumps(meta, default=str),
        **series,
    )
    return path


def load_trajectory(path: str | Path) -> dict[str, Any]:
    """Read a file written by :func:`save_trajectory` or :func:`save_extract`.

    Returns arrays ``t`` (n,) [s], ``zmp_ref`` (n, 2) [m], ``com`` (n, 3, 2) (an extract
    keeps no velocities, NaN, and accelerations only where there is no claimed ZMP),
    ``zmp_claimed`` (n, 2) [m] or None, the ``meta`` dict, and the masks ``kept`` and
    ``exact`` (n,) of the samples stored and stored exactly (all true for a whole
    trajectory).
    """
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays.pop("meta")))
    if meta.get("format") == EXTRACT_FORMAT:
        return _from_extract(arrays, meta)
    out: dict[str, Any] = {**arrays, "meta": meta}
    if out["zmp_claimed"].shape[0] == 0:
        out["zmp_claimed"] = None
    out["kept"] = out["exact"] = np.ones(len(out["t"]), dtype=bool)
    return out


def file_digest(path: str | Path) -> str:
    """SHA-1 of a file's bytes: how an extract names the whole trajectory it came from."""
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


def extract_series(data: dict[str, Any]) -> dict[str, np.ndarray]:
    """The (n, 2) series an extract keeps of a loaded trajectory, by name."""
    out = {"zmp_ref": data["zmp_ref"], "com_pos": data["com"][:, 0]}
    if data["zmp_claimed"] is not None:
        out["zmp_claimed"] = data["zmp_claimed"]
    else:
        out["com_acc"] = data["com"][:, 2]
    for name in data["meta"].get("series", []):
        out[name] = data[name]
    return out


def save_extract(
    path: str | Path,
    data: dict[str, Any],
    kept: Sequence[int] | np.ndarray,
    exact: np.ndarray,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write an extract of a loaded whole trajectory ``data`` (see the module docstring).

    kept : sample indices to store (any order; duplicates ignored).
    exact : (n,) bool, the samples stored bit for bit (they are stored whatever ``kept``
        says); the other kept samples are rounded to :data:`EXTRACT_QUANTUM`, as is a
        non-finite value never (it is stored exactly).
    meta : added to the file's meta (generator, params, scenario, extras come from data).
    Raises ValueError if the trajectory's times are not ``t[0] + k dt``.
    """
    path = Path(path)
    t = np.asarray(data["t"], dtype=float)
    n = len(t)
    dt = float(t[1] - t[0]) if n > 1 else 0.0
    if not np.array_equal(t, t[0] + np.arange(n) * dt):
        raise ValueError(f"{path.name}: the trajectory's times are not a uniform grid")
    series = extract_series(data)
    exact = np.asarray(exact, dtype=bool).copy()
    for values in series.values():
        # kept exactly: non-finite samples and those of a diverged run (beyond EXTRACT_LIMIT_M,
        # where rounding to the quantum would overflow an int64)
        exact |= ~(np.abs(values) < EXTRACT_LIMIT_M).all(axis=1)
    samples = np.union1d(np.asarray(kept, dtype=np.int64), np.flatnonzero(exact))
    on_grid = ~exact[samples]
    arrays: dict[str, np.ndarray] = {
        "samples": np.diff(samples, prepend=0),
        "exact": exact[samples].astype(np.uint8),
    }
    for name, values in series.items():
        values = np.asarray(values, dtype=float)[samples]
        arrays[f"{name}__exact"] = values[~on_grid]
        q = np.rint(values[on_grid] / EXTRACT_QUANTUM).astype(np.int64)
        arrays[f"{name}__rounded"] = np.diff(np.diff(q, axis=0, prepend=0), axis=0, prepend=0)
    info = {
        **{k: data["meta"].get(k) for k in ("generator", "params", "scenario", "extras")},
        **({"series": data["meta"]["series"]} if "series" in data["meta"] else {}),
        **(meta or {}),
        "format": EXTRACT_FORMAT,
        "n": n,
        "t0_s": float(t[0]),
        "dt_s": dt,
        "quantum": EXTRACT_QUANTUM,
    }
    arrays["meta"] = np.array(json.dumps(info, sort_keys=True, default=str))
    _write_archive(path, arrays)
    return path


def _write_archive(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """An .npz (LZMA-compressed zip of .npy members) with fixed member dates, written
    atomically: the same arrays give the same bytes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w") as archive:
        for name, array in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asarray(array).copy(order="C"), allow_pickle=False)
            member = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            member.compress_type = zipfile.ZIP_LZMA
            member.external_attr = 0o644 << 16
            archive.writestr(member, buffer.getvalue())
    tmp.replace(path)


def _from_extract(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> dict[str, Any]:
    n = int(meta["n"])
    samples = np.cumsum(arrays["samples"])
    exact = arrays["exact"].astype(bool)
    grid = np.arange(n)

    def series(name: str) -> np.ndarray | None:
        if f"{name}__exact" not in arrays:
            return None
        values = np.empty((len(samples), 2))
        values[exact] = arrays[f"{name}__exact"]
        rounded = np.cumsum(np.cumsum(arrays[f"{name}__rounded"], axis=0), axis=0)
        values[~exact] = rounded * meta["quantum"]
        full = np.column_stack([np.interp(grid, samples, values[:, j]) for j in range(2)])
        full[samples] = values
        return full

    com = np.full((n, 3, 2), np.nan)
    com[:, 0] = series("com_pos")
    acc = series("com_acc")
    if acc is not None:
        com[:, 2] = acc
    kept = np.zeros(n, dtype=bool)
    kept[samples] = True
    exact_mask = np.zeros(n, dtype=bool)
    exact_mask[samples[exact]] = True
    return {
        "t": meta["t0_s"] + grid * meta["dt_s"],
        "zmp_ref": series("zmp_ref"),
        "com": com,
        "zmp_claimed": series("zmp_claimed"),
        **{name: series(name) for name in meta.get("series", [])},
        "meta": meta,
        "kept": kept,
        "exact": exact_mask,
    }
