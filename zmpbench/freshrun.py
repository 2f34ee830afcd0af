"""One benchmark job in a fresh Python interpreter (``python -m zmpbench.freshrun``), for
:class:`zmpbench.executors.LocalExecutor`: a forked child would count its parent's pages,
a fresh interpreter counts what one run, imports included, needs (``peak_rss_mb``)."""

from __future__ import annotations

import pickle
import time
from typing import Any

from zmpbench.bench import Job, evaluate, failed_row
from zmpbench.cpus import pin


class FreshRun:
    """One job in a fresh interpreter (``python -m zmpbench.freshrun``): the pickled job
    on its stdin, the pickled row, with its peak memory, on its stdout."""

    def __init__(self, job: Job, cpus: set[int] | None = None) -> None:
        import subprocess
        import sys
        import tempfile

        self.job, self.cpus, self.done, self.left = job, cpus, False, []
        self.start = time.monotonic()
        self.stderr = tempfile.TemporaryFile()  # a pipe could fill up and block the child
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "zmpbench.freshrun"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            start_new_session=True,  # Ctrl-C is the parent's; it stops the child
        )
        try:
            self.proc.stdin.write(pickle.dumps(job))
            self.proc.stdin.close()
        except BrokenPipeError:  # died at start: collect() reports how
            pass
        self.pid, self.fd = self.proc.pid, self.proc.stdout.fileno()
        if cpus:  # before its imports are over: start-up takes far longer than this
            pin(self.pid, cpus)

    def fileno(self) -> int:
        return self.fd

    def collect(self) -> tuple[Job, dict[str, Any]]:
        self.done = True
        data = self.proc.stdout.read()
        self.proc.stdout.close()
        code = self.proc.wait()
        try:
            row = pickle.loads(data)
        except Exception:
            self.stderr.seek(0)
            tail = self.stderr.read().decode(errors="replace").strip().splitlines()[-1:]
            row = failed_row(
                self.job,
                f"interpreter exited with {code}: {tail[0] if tail else 'no output'}",
            )
        self.stderr.close()
        return self.job, timed_row(row, self.start)

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait()
        self.proc.stdout.close()
        self.stderr.close()


def timed_row(row: dict[str, Any], start: float) -> dict[str, Any]:
    """``row`` with the job's wall time [ms] from its process's start to its row back."""
    row["wall_ms"] = (time.monotonic() - start) * 1e3
    return row


def peak_rss_mb() -> float:
    """This process's peak resident memory [MB]. On Linux the high-water mark of its own
    address space (``VmHWM``): ``ru_maxrss`` would carry over the peak of the parent a
    fresh interpreter was started from (exec keeps it), not this run's."""
    import resource
    import sys

    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB; bytes on macOS
    return peak / (1024.0**2 if sys.platform == "darwin" else 1024.0)


def main() -> None:
    """Entry of a fresh interpreter: a pickled Job on stdin, the pickled row on stdout."""
    import sys

    job = pickle.loads(sys.stdin.buffer.read())
    row = evaluate(job)
    row["peak_rss_mb"] = peak_rss_mb()
    sys.stdout.buffer.write(pickle.dumps(row))


if __name__ == "__main__":
    main()
