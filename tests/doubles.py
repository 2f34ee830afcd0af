"""Test doubles shared by the test modules: toy generators and helpers (no tests here).

Test modules import from here, never from each other. The generators follow the plugin
convention of the README: each constructor argument is checked with
:mod:`zmpbench.params` and stored unchanged as ``self.<name>``.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from zmpbench import OfflineGenerator, OnlineGenerator
from zmpbench.errors import ParameterError
from zmpbench.model import CartTable
from zmpbench.params import check_choice, check_positive


def pad_end(values: np.ndarray, preview: int) -> np.ndarray:
    """values (n, ...) followed by ``preview`` copies of its last entry: the windows a
    generator must see, written independently of the WindowSource under test."""
    return np.concatenate([values, np.repeat(values[-1:], preview, axis=0)])


EPS = float(np.finfo(float).eps)


def gamma(n: int) -> float:
    """The bound n eps / (1 - n eps) on the relative rounding error of a sum of n products
    (Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed., section 3.1): it
    holds for any order of summation, fused or not, so on any CPU and with any BLAS."""
    return n * EPS / (1.0 - n * EPS)


def rest_rounding_bound(
    A: np.ndarray,
    B: np.ndarray,
    state: np.ndarray,
    window: np.ndarray,
    ticks: int,
    C: np.ndarray | None = None,
    D: np.ndarray | None = None,
) -> np.ndarray:
    """Worst-case rounding error [units of the outputs] of a linear recursion held at rest.

    s(k+1) = A s(k) + B w(k), outputs y = C s + D w (default: y = s), started at its rest
    point ``state`` (ns,) under the constant ``window`` (nw,): in exact arithmetic it never
    moves. Each tick's products are rounded by at most gamma(n) (|A| |s| + |B| |w|)
    elementwise (n = ns + nw terms a row), and as much again is allowed for the rounding
    of the entries of A and B themselves (each formed by far fewer than n operations):
    so a tick adds at most d = 2 gamma(n) (|A| |s| + |B| |w|), and the error after
    ``ticks`` ticks is at most sum_k |A^k| d, to first order. Returns that bound for every
    output (C: as many rows as outputs).
    """
    n_s = A.shape[0]
    C = np.eye(n_s) if C is None else C
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else D
    state, window = np.abs(state), np.abs(window)
    drift = 2.0 * gamma(A.shape[1] + B.shape[1]) * (np.abs(A) @ state + np.abs(B) @ window)
    spread, power = np.zeros((n_s, n_s)), np.eye(n_s)
    for _ in range(ticks):
        spread += np.abs(power)
        power = A @ power
    out = 2.0 * gamma(C.shape[1] + D.shape[1]) * (np.abs(C) @ state + np.abs(D) @ window)
    return np.abs(C) @ spread @ drift + out


class Spy(OnlineGenerator):
    """Records every window it is given and holds the CoM above the current reference.

    fail_at / nan_at : tick at which it raises / emits a NaN velocity (-1: never);
    shape : the shape of the CoM state it returns (wrong on purpose when not (3, 2)).
    """

    def __init__(
        self,
        preview_samples: int = 10,
        fail_at: int = -1,
        nan_at: int = -1,
        shape: tuple[int, ...] = (3, 2),
    ) -> None:
        super().__init__()
        check_positive("preview_samples", preview_samples + 1, integer=True)  # 0 allowed
        self.preview_samples = preview_samples
        self.fail_at = fail_at
        self.nan_at = nan_at
        self.shape = shape
        self.windows: list[np.ndarray] = []

    def preview(self, model: CartTable) -> int:
        return self.preview_samples

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.k = 0

    def step(self, window: np.ndarray) -> tuple[np.ndarray, None]:
        self.windows.append(window)
        if self.k == self.fail_at:
            raise RuntimeError("boom at the third tick")
        state = np.zeros(self.shape)
        state[0] = window[0]
        if self.k == self.nan_at:
            state[1, 0] = np.nan
        self.k += 1
        return state, None


class Faulty(OnlineGenerator):
    """Misbehaves on purpose at its third tick: raises, returns NaN, sleeps for 60 s or
    kills its process with SIGSEGV."""

    def __init__(self, mode: str = "raise") -> None:
        super().__init__()
        check_choice("mode", mode, ("raise", "nan", "sleep", "none", "crash"))
        self.mode = mode

    def preview(self, model: CartTable) -> int:
        return 5

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.k, self.x = 0, x0.copy()

    def step(self, window: np.ndarray) -> tuple[np.ndarray, None]:
        self.k += 1
        if self.k == 3:
            if self.mode == "raise":
                raise RuntimeError("deliberate failure in the third tick")
            if self.mode == "nan":
                return np.full((3, 2), np.nan), None
            if self.mode == "sleep":
                time.sleep(60)
            if self.mode == "crash":  # as a segfault in a native solver would (quietly)
                faulthandler.disable()
                os.kill(os.getpid(), signal.SIGSEGV)
        return self.x, None


class Peeker(OnlineGenerator):
    """Declares no preview and scales the current sample; never checks its parameter."""

    def __init__(self, gain: float = 1.0) -> None:
        super().__init__()
        self.gain = gain

    def preview(self, model: CartTable) -> int:
        return 0

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.k, self.x = 0, x0.copy()

    def step(self, window: np.ndarray) -> tuple[np.ndarray, None]:
        self.k += 1
        self.x = self.x.copy()
        self.x[0] = window[0] * self.gain
        return self.x, None


class Leaky(Peeker):
    """Keeps state across runs: reset() forgets to restore it."""

    count = 0

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.x = x0.copy()
        Leaky.count += 1
        self.x[0] += 1e-3 * Leaky.count


class LastSample(OnlineGenerator):
    """Holds the CoM above the furthest sample it is shown (preview 10); checks its gain."""

    def __init__(self, gain: float = 1.0) -> None:
        super().__init__()
        check_positive("gain", gain)
        self.gain = gain

    def preview(self, model: CartTable) -> int:
        return 10

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.x = x0.copy()

    def step(self, window: np.ndarray) -> tuple[np.ndarray, None]:
        self.x = self.x.copy()
        self.x[0] = window[-1] * self.gain
        return self.x, None


class Standing(OfflineGenerator):
    """Offline: the CoM rests above the first reference sample, whatever comes next."""

    def solve(self, zmp: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, None]:
        states = np.zeros((zmp.shape[0], 3, 2))
        states[:, 0] = zmp[0]
        return states, None


class Logged(OfflineGenerator):
    """Offline, as :class:`Standing`, after ``hold_s`` of sleep; appends to the file ``log``
        one line per solve: its start and end (monotonic clock [s]), the CPUs it may run on as
    it starts, and its process."""

    def __init__(self, log: str = "", hold_s: float = 0.2) -> None:
        super().__init__()
        self.log, self.hold_s = log, float(hold_s)

    def solve(self, zmp: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, None]:
        start = time.monotonic()
        cpus = ",".join(map(str, sorted(os.sched_getaffinity(0))))
        time.sleep(self.hold_s)
        with open(self.log, "a") as fh:
            fh.write(f"{start} {time.monotonic()} {cpus} {os.getpid()}\n")
        return Standing().solve(zmp, x0)


class DcmFeedback(OnlineGenerator):
    """The DCM of the exponentially weighted preview, with feedback: given the measured
    state it commands p = p_ref + (1 + k_xi/w)(xi_measured - xi) (the template plugin's
    method). ``broken`` {"none", "nan", "drift", "plan-shape", "command-shape"}: a defect
    for the conformance check or the loop to find (no command, a NaN command, a plan that
    ignores the state, a plan (2, 3), a command (3,)). ``answer`` {"array", "list",
    "reused"}: its answer as fresh arrays, as lists, or in arrays it overwrites each tick."""

    receives = frozenset({"state"})

    def __init__(
        self, preview_samples: int = 320, k_xi: float = 3.0, broken: str = "", answer="array"
    ) -> None:
        super().__init__()
        check_positive("preview_samples", preview_samples, integer=True)
        check_positive("k_xi", k_xi)
        defects = ("", "none", "nan", "drift", "plan-shape", "command-shape")
        check_choice("broken", broken, defects)
        check_choice("answer", answer, ("array", "list", "reused"))
        self.preview_samples = int(preview_samples)
        self.k_xi = k_xi
        self.broken = broken
        self.answer = answer
        self.calls = 0
        self._plan, self._command = np.empty((3, 2)), np.empty(2)

    def preview(self, model: CartTable) -> int:
        return self.preview_samples

    def setup(self, model: CartTable) -> None:
        super().setup(model)
        decay = np.exp(-model.omega * model.dt_s * np.arange(self.preview_samples + 1))
        self.weights = np.r_[decay[:-1] - decay[1:], decay[-1]]
        self.hold = decay[1]

    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        self.c = np.asarray(x0[0], dtype=float).copy()

    def step(self, window, state=None):
        self.calls += 1
        w = self.model.omega
        xi = self.weights @ window
        c = self.c if state is None else np.asarray(state[0], dtype=float)
        if self.broken == "drift" and state is not None:  # 1 mm off what it was handed
            c = c + 1e-3
        plan = np.stack([c, w * (xi - c), w * w * (c - window[0])])
        self.c = xi + (c - xi) * self.hold
        if state is None:
            return plan, None
        if self.broken == "none":
            return plan, None
        command = window[0] + (1.0 + self.k_xi / w) * (state[0] + state[1] / w - xi)
        if self.broken == "nan":
            command = command * np.nan
        elif self.broken == "plan-shape":
            plan = plan.reshape(2, 3)
        elif self.broken == "command-shape":
            command = np.r_[command, 0.0]
        if self.answer == "list":
            return plan.tolist(), command.tolist()
        if self.answer == "reused":
            self._plan[...], self._command[...] = plan, command
            return self._plan, self._command
        return plan, command


class EvenTicks(Peeker):
    """Runs like Peeker, but its set-up refuses a model whose control period is not a
    whole number of milliseconds (a setting that does not fit the model)."""

    def setup(self, model) -> None:
        super().setup(model)
        if abs(model.dt_s * 1e3 - round(model.dt_s * 1e3)) > 1e-9:
            raise ParameterError(f"dt_s={model.dt_s:g} must be a whole number of ms")


class NotAGenerator:
    """What a plugin's entry point may wrongly name: a class that is not a Generator."""


class UnreadableParams(Peeker):
    """Runs like Peeker, but reading its parameters back raises (a broken plugin)."""

    def get_params(self) -> dict:
        raise RuntimeError("deliberately unreadable parameters")


def zmpbench_process(
    *args: str, cwd: str | Path, env: dict | None = None, timeout: float = 600
) -> subprocess.CompletedProcess:
    """``python -m zmpbench ARGS`` in a process of its own, run in ``cwd`` (from a clone's
    folder, the clone's own code runs), its output captured."""
    return subprocess.run(
        [sys.executable, "-m", "zmpbench", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
