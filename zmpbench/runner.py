"""Drive a generator over a reference and collect a :class:`Trajectory`.

The runner owns the reference: at tick k an online generator receives a fresh copy of the
window [k, k + preview] of the reference (padded at the end with its last value; see
:class:`zmpbench.reference.WindowSource`), so it can never read further ahead than it
declares. Failures never escape: a generator that
raises or returns wrong shapes or non-finite values gives a Trajectory with
``status="failed"`` and the error message. A generator's optional packages are imported
(``import_dependencies``) before ``setup`` and timed apart: ``import_s`` is the first such
import in this process of the same packages, so a one-time import is never set-up time.
"""

from __future__ import annotations

import time
import traceback
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from zmpbench.errors import (
    GeneratorFailure,
    MissingDependency,
    ParameterError,
    ShortStandingWarning,
    ZmpBenchError,
)
from zmpbench.generators.base import Generator, OfflineGenerator, OnlineGenerator, receives_of
from zmpbench.model import CartTable
from zmpbench.reference import Reference
from zmpbench.trajectory import Trajectory

#: how the error of a run failed by a ParameterError (a parameter that does not fit the
#: model, raised in ``setup``) begins; its message follows, without a source location
PARAMETER_ERROR = "ParameterError: "
#: first measured import time [s] per package set (a generator class without ``requires``:
#: per class), once per process; later imports of the same packages are free
_IMPORT_S: dict[tuple, float] = {}


def model_for(reference: Reference, model: CartTable | None = None) -> CartTable:
    """``model``, checked against the reference's period, or by default the reference's
    dt with the default height and gravity (what a run of ``reference`` uses)."""
    model = model or CartTable(dt_s=reference.dt_s)
    if abs(model.dt_s - reference.dt_s) > 1e-12:
        raise ValueError(f"model dt_s={model.dt_s} differs from reference dt_s={reference.dt_s}")
    return model


def missing_inputs(generator: Generator, reference: Reference) -> list[str]:
    """What ``generator`` declares it receives that ``reference`` lacks, in words: "support
    polygons" (``receives`` holds "support", read from the instance) and "a footstep plan"
    ("plan"); a ZMP CSV's reference has neither. The one place that reads these
    declarations for a check before a run."""
    declared = receives_of(generator)
    receives = {  # what the generator receives -> whether the reference has it
        "support polygons": ("support" in declared, reference.polygon_index is not None),
        "a footstep plan": ("plan" in declared, reference.plan is not None),
    }
    return [what for what, (needed, there) in receives.items() if needed and not there]


def check_preview(
    generator: Generator,
    n_samples: int,
    model: CartTable,
    where: str = "the reference",
    setting: str = "{}",
) -> int | None:
    """The preview of ``generator`` on ``model`` (None: offline), refused where it reaches
    beyond a reference of ``n_samples`` samples.

    At tick 0 a window of ``preview + 1`` samples already holds the whole reference when
    ``preview = n_samples - 1``; every sample past its end repeats the last one (the
    window is padded), so a longer preview adds nothing but memory and set-up time (gains
    of that length, a padded reference of ``n_samples + preview`` rows). Called before
    ``setup``, which is where a long preview costs. Raises ParameterError naming the
    generator, both lengths and, where one integer parameter sets the preview, the
    largest value that fits, spelled by ``setting`` (e.g. ``"--param {}"``); also the
    ParameterError ``preview`` itself raises (a period that is not a whole number of
    control periods, :func:`zmpbench.params.ticks_per`). See
    ``docs/methods.md#how-a-generator-is-run``.
    """
    preview = generator.preview(model)
    if preview is None or int(preview) <= n_samples - 1:
        return preview
    name = getattr(generator, "id", None) or type(generator).__name__
    fits = _fitting_settings(generator, n_samples - 1, model)
    give = (
        f"give {' or '.join(setting.format(f'{k}={v}') for k, v in fits)} or less"
        if fits
        else f"give parameters that preview at most {n_samples - 1} samples"
    )
    raise ParameterError(
        f"{name} previews {int(preview)} samples ({int(preview) * model.dt_s:.4g} s) but "
        f"{where} has {n_samples} samples ({(n_samples - 1) * model.dt_s:.4g} s): a window "
        f"past its last sample only repeats that sample; {give}"
    )


def preview_beyond(
    instance: Any, gid: str, scenarios: list[str], model: CartTable, lengths: dict[str, int]
) -> str:
    """Why ``instance`` previews beyond one of the ``scenarios`` (the message of
    :func:`check_preview`), or "": known when an experiment file is loaded, so such a file
    is refused before any run. A preview the instance cannot give on ``model`` (a
    period that is not a whole number of ticks) is left to its run: a failed row."""
    from zmpbench.scenarios import scenario_samples

    if instance is None:
        return ""
    try:
        preview = instance.preview(model)
    except Exception:  # the run records it as a failed row
        return ""
    if preview is None:
        return ""
    instance.id = gid
    for sc in scenarios:
        if sc not in lengths:
            lengths[sc] = scenario_samples(sc, model.dt_s)
        n = lengths[sc]  # to within a sample: refuse beyond that
        if int(preview) > n:
            try:
                check_preview(instance, n, model, sc, "{}")
            except ZmpBenchError as exc:
                return str(exc)
    return ""


def _fitting_settings(generator: Generator, bound: int, model: CartTable) -> list[tuple]:
    """(integer parameter, the largest value <= its own with a preview <= bound), for each
    integer parameter whose lowering brings the preview within ``bound`` (bisection: the
    preview grows with such a parameter)."""
    params = generator.get_params()
    cls = type(generator)

    def preview_with(name: str, value: int) -> int | None:
        try:
            return cls(**{**params, name: value}).preview(model)
        except Exception:  # a value the checks refuse
            return None

    out = []
    for name, value in params.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 2:
            continue
        low = preview_with(name, 1)
        if low is None or low > bound or preview_with(name, value) == low:
            continue
        lo, hi = 1, value  # preview(lo) <= bound < preview(hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            got = preview_with(name, mid)
            lo, hi = (mid, hi) if got is not None and got <= bound else (lo, mid)
        out.append((name, lo))
    return out


def run(
    generator: Generator,
    reference: Reference,
    model: CartTable | None = None,
) -> Trajectory:
    """Run ``generator`` on ``reference`` in open loop; never raises for a failing generator.

    model : cart-table model; its dt_s must equal the reference's (default: the
    reference's dt with the default height and gravity).
    """
    return isolated(generator, reference, model_for(reference, model), _open_loop)


class RunState:
    """What a driver fills while it runs one generator on one reference, and the
    :class:`Trajectory` it becomes (:meth:`result`).

    com : (n, 3, 2) CoM states, NaN where not reached; claimed : (n, 2) desired ZMP or
    None; step_s : (n,) time of each generator call [s] or None (offline); setup_s,
    import_s [s]; preview : samples handed over per tick; extras : JSON-serialisable facts;
    fields : further keyword arguments of ``result_type`` (a closed-loop run's series).
    """

    def __init__(
        self,
        generator: Generator,
        reference: Reference,
        model: CartTable,
        result_type: type[Trajectory] = Trajectory,
    ) -> None:
        n = reference.n
        self.generator = generator
        self.reference = reference
        self.model = model
        self.result_type = result_type
        self.name = getattr(generator, "id", None) or type(generator).__name__
        self.com = np.full((n, 3, 2), np.nan)
        self.claimed: np.ndarray | None = None
        self.step_s: np.ndarray | None = None
        self.setup_s = float("nan")
        self.import_s = float("nan")
        self.preview = n - 1
        self.extras: dict = {}
        self.fields: dict = {}
        self.unreadable = ""
        try:  # parameters that cannot be read make a failed run like any other failure
            self.params = dict(generator.get_params())
        except Exception as exc:
            self.params = {}
            self.unreadable = f"get_params() raised {type(exc).__name__}: {exc}"

    def result(self, status: str, message: str = "") -> Trajectory:
        """The run as a ``result_type`` with this status and message."""
        return self.result_type(
            self.name, self.params, self.reference.name, self.reference.t, self.com,
            self.claimed, self.preview, self.setup_s, self.step_s, status, message,
            self.extras, self.import_s, **self.fields,
        )  # fmt: skip


#: a driver's body: given the run and the perf_counter time its setup started, fill it
Drive = Callable[[RunState, float], None]


def isolated(
    generator: Generator,
    reference: Reference,
    model: CartTable,
    drive: Drive,
    result_type: type[Trajectory] = Trajectory,
) -> Trajectory:
    """Import (timed apart), set up and ``drive`` a generator, isolating its failures.

    The shared frame of every driver (this module's open loop, :mod:`zmpbench.loop`'s
    closed loop): warnings are collected into ``extras["warnings"]``, a
    :class:`MissingDependency` gives a ``skipped`` result, any other exception a
    ``failed`` one naming where it was raised; nothing escapes.
    """
    state = RunState(generator, reference, model, result_type)
    if state.unreadable:
        return state.result("failed", state.unreadable)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            state.import_s = timed_import(generator)
            t0 = time.perf_counter()
            generator.setup(model)
            drive(state, t0)
        messages = [str(w.message) for w in caught]
        if messages:
            state.extras["warnings"] = sorted(set(messages))
        for w in caught:
            if issubclass(w.category, ShortStandingWarning):
                warnings.warn(w.message, ShortStandingWarning, stacklevel=3)
        state.extras.update(generator.extras)
    except MissingDependency as exc:  # an optional package: the run is skipped, not failed
        return state.result("skipped", str(exc))
    except ParameterError as exc:  # a setting that does not fit this model: the user's to fix
        return state.result("failed", f"{PARAMETER_ERROR}{exc}")
    except Exception as exc:  # failure isolation: everything becomes a failed result
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        where = f" (at {frame.filename.rsplit('/', 1)[-1]}:{frame.lineno})"
        return state.result("failed", f"{type(exc).__name__}: {exc}{where}")
    return state.result("ok")


def _open_loop(state: RunState, t0: float) -> None:
    """The open-loop body: an offline solve, or the online ticks on the generator's own
    model."""
    generator, reference, n = state.generator, state.reference, state.reference.n
    if isinstance(generator, OfflineGenerator):
        # an offline method plans once, from what is known at the start
        out_com, out_zmp = solve_offline(generator, reference)
        state.setup_s = time.perf_counter() - t0
        state.com[:] = check_array("CoM states", out_com, (n, 3, 2))
        if out_zmp is not None:
            state.claimed = check_array("desired ZMP", out_zmp, (n, 2))
    elif isinstance(generator, OnlineGenerator):
        state.setup_s = time.perf_counter() - t0
        state.preview = int(generator.preview(state.model))
        ticks = OnlineTicks(generator, state.name, reference, state.preview)
        state.step_s, state.claimed, driver_s = _run_online(generator, ticks, state.com)
        state.fields["driver_s"] = driver_s
    else:
        raise GeneratorFailure(f"{type(generator).__name__} is neither online nor offline")


def solve_offline(
    generator: OfflineGenerator, reference: Reference
) -> tuple[np.ndarray, np.ndarray | None]:
    """``generator.solve`` on the reference known at the start, with the inputs it
    declares (``plan=`` the footstep plan known at the start, or None)."""
    known = reference.known_zmp(0).copy()
    inputs = {}
    if "plan" in receives_of(generator):
        inputs["plan"] = reference.known_plan(0)
    return generator.solve(known, reference.x0.copy(), **inputs)


def timed_import(generator: Generator) -> float:
    """Call ``generator.import_dependencies()``; the first measured duration [s] in this
    process for its packages (``requires``, or its class when it declares none). A child
    forked after the parent imported them inherits the parent's measurement."""
    key = tuple(generator.requires) or (type(generator),)
    t0 = time.perf_counter()
    generator.import_dependencies()
    return _IMPORT_S.setdefault(key, time.perf_counter() - t0)


def check_array(what: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape``, all finite (else GeneratorFailure)."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise GeneratorFailure(f"{what} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise GeneratorFailure(f"{what} is not finite at index {tuple(int(i) for i in bad)}")
    return arr


class OnlineTicks:
    """What an online generator receives tick by tick: the window and the inputs it
    declares (``receives``, read once here), cut from the reference as known at the tick.

    Checks on construction: a non-negative preview, support polygons where the generator
    receives them (GeneratorFailure), and a standing phase longer than the preview
    (ShortStandingWarning otherwise). ``inputs(k)`` holds ``support`` and ``plan`` where
    declared, and ``state=None`` where the generator receives a state (open loop; the
    closed loop's feedback mode overwrites it); ``state_alone``: the state is all it
    receives, and both drivers pass ``state=`` without building the inputs.
    """

    def __init__(
        self, generator: OnlineGenerator, name: str, reference: Reference, preview: int
    ) -> None:
        if preview < 0:
            raise GeneratorFailure(f"preview(model) must be >= 0, got {preview}")
        if reference.standing_samples <= preview:
            warnings.warn(
                f"the reference {reference.name!r} stands still for "
                f"{reference.standing_samples} samples but {name!r} previews {preview}: the "
                "start is not at rest for this method and a transient follows; lengthen the "
                "standing phase",
                ShortStandingWarning,
                stacklevel=4,
            )
        self.receives = receives_of(generator)
        self.support = "support" in self.receives
        self.plan = "plan" in self.receives
        self.state = "state" in self.receives
        self.state_alone = self.state and not (self.support or self.plan)
        if self.support and reference.polygon_index is None:
            raise GeneratorFailure(
                f"{name!r} needs support polygons, and reference {reference.name!r} has none"
            )
        self.reference = reference
        self.source = reference.window_source(preview, support=self.support)

    def window(self, k: int) -> np.ndarray:
        """(preview + 1, 2) reference ZMP of ticks k .. k + preview [m], as known at k."""
        return self.source.zmp(k)

    def inputs(self, k: int) -> dict[str, Any]:
        """The keyword arguments of tick k's ``step`` besides the window."""
        out: dict[str, Any] = {}
        if self.support:
            out["support"] = self.source.support(k)
        if self.plan:
            out["plan"] = self.source.plan(k)
        if self.state:
            out["state"] = None
        return out


def check_tick(k: int, state: object) -> None:
    """A tick's CoM state must have shape (3, 2) (else GeneratorFailure)."""
    if np.shape(state) != (3, 2):
        raise GeneratorFailure(f"tick {k}: CoM state has shape {np.shape(state)}, expected (3, 2)")


def _run_online(
    generator: OnlineGenerator, ticks: OnlineTicks, com: np.ndarray
) -> tuple[np.ndarray, np.ndarray | None, float]:
    """The ticks: (each call's time [s], the claimed ZMPs or None, the loop's own time
    besides the calls [s], read from one clock reading either side of the loop)."""
    reference = ticks.reference
    n = reference.n
    step_s, claimed, has_claim = np.empty(n), np.full((n, 2), np.nan), True
    generator.reset(reference.x0.copy(), reference.zmp[0].copy())
    clock, step, ndarray = time.perf_counter_ns, generator.step, np.ndarray
    window_at, inputs_at = ticks.window, ticks.inputs
    plain, state_alone = not ticks.receives, ticks.state_alone
    start = clock()
    for k in range(n):
        window = window_at(k)
        if plain:
            t0 = clock()
            state, zmp = step(window)
        elif state_alone:  # the closed loop's feedback mode calls it so too
            t0 = clock()
            state, zmp = step(window, state=None)
        else:
            inputs = inputs_at(k)
            t0 = clock()
            state, zmp = step(window, **inputs)
        step_s[k] = clock() - t0
        if type(state) is not ndarray or state.shape != (3, 2):  # the usual answer: no call
            check_tick(k, state)
        com[k] = state
        if zmp is None:
            has_claim = False
        else:
            claimed[k] = zmp
    driver_s = (clock() - start - step_s.sum()) * 1e-9
    step_s *= 1e-9
    if not np.all(np.isfinite(com)):
        bad = int(np.argwhere(~np.isfinite(com))[0, 0])
        raise GeneratorFailure(f"CoM state is not finite from tick {bad} on")
    return step_s, (claimed if has_claim else None), driver_s
