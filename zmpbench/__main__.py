"""``python -m zmpbench`` and the ``zmpbench`` script: the command line
(:mod:`zmpbench.cli`), each benchmark process on one BLAS thread."""

import os
import sys

#: the variables that set numpy's BLAS threads
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def entry() -> int:
    """Run the command line with one BLAS thread per process, unless the environment sets
    it: each run computes on one core, as its per-tick times are reported, and the runs
    executed side by side do not oversubscribe the cores (docs/experiments.md#threads).
    Set before numpy loads its BLAS; the Python API leaves the setting to its user."""
    for var in THREAD_VARIABLES:
        os.environ.setdefault(var, "1")
    from zmpbench.cli import main

    try:
        return main()
    except BrokenPipeError:  # the output piped into a reader that stopped (`| head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(entry())
