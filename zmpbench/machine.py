"""Which machine results are measured on: the key that resumes runs and heads reports."""

from __future__ import annotations

import functools
import os
import platform
from pathlib import Path


def cpu_name() -> str:
    """The CPU model, from /proc/cpuinfo where there is one."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@functools.cache
def machine_id() -> str:
    """Where results were measured: host name, CPU model and core count.

    A results file resumes only rows measured on this machine; rows from another machine
    (the committed reports, say) are measured again, and the newest row of a key is the
    one reports use.
    """
    return f"{platform.node()} / {cpu_name()} / {os.cpu_count()} cores"
