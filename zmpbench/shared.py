"""A folder the jobs of one local run share: what one job computes that others repeat.

Every job runs in a child process of its own (:mod:`zmpbench.executors`), so jobs cannot
share memory; a push-recovery job in stabilizer mode computes its generator's open-loop
pattern, the same for the eight directions and phases of that generator on that walk.
:class:`zmpbench.executors.LocalExecutor` makes a temporary folder for the duration of
its jobs and names it in the environment its children inherit (:data:`SHARED_DIR_ENV`);
:func:`shared` returns an entry's stored value, computing and storing it (atomically)
where it is missing. Without the folder (a job evaluated in-process, on a Dask worker)
every job computes its own: the results are the same either way, as the value is a
deterministic function of its key.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: the environment variable naming the folder of the current run, if any
SHARED_DIR_ENV = "ZMPBENCH_SHARED_DIR"


def shared(key: str, compute: Callable[[], Any]) -> tuple[Any, bool]:
    """The value stored under ``key`` in the run's folder, or ``compute()`` (stored there
    for the next job); and whether it was computed here. Without a folder: computed."""
    folder = os.environ.get(SHARED_DIR_ENV)
    if not folder or not Path(folder).is_dir():
        return compute(), True
    path = Path(folder) / (hashlib.sha1(key.encode()).hexdigest() + ".pkl")
    try:
        with path.open("rb") as f:
            return pickle.load(f), False
    except (OSError, pickle.UnpicklingError, EOFError):
        pass
    value = compute()
    with tempfile.NamedTemporaryFile("wb", dir=folder, delete=False) as f:
        try:
            pickle.dump(value, f)
        except Exception:  # a value that cannot be stored is computed by every job
            stored = False
        else:
            stored = True
    if stored:
        os.replace(f.name, path)  # atomic: a reader sees the whole value or none
    else:
        os.unlink(f.name)
    return value, True


@contextmanager
def shared_folder() -> Iterator[Path]:
    """A temporary folder named in :data:`SHARED_DIR_ENV` while the block runs (children
    forked inside it inherit it), removed after; an enclosing one is kept."""
    if os.environ.get(SHARED_DIR_ENV):
        yield Path(os.environ[SHARED_DIR_ENV])
        return
    with tempfile.TemporaryDirectory(prefix="zmpbench-shared-") as folder:
        os.environ[SHARED_DIR_ENV] = folder
        try:
            yield Path(folder)
        finally:
            os.environ.pop(SHARED_DIR_ENV, None)
