"""Experiments: TOML files in ``experiments/`` that say what to run (data, never code).

docs/experiments.md documents the format: every key, with its type, default and meaning,
and the ``[report]`` table. An experiment file, in short::

    title = "Preview length against accuracy"
    description = "..."            # one paragraph for the report
    order = 30                     # position in REPORT.md
    scenarios = ["straight:ramped", "straight:stepped"]   # or ["*"]: every scenario
    # "file:plans/walk.toml[:stepped]": a footstep plan file, relative to this one
    exclusive = true               # one at a time, on a core of their own (timing)
    repeats = 5                    # run each job 5 times, times as medians and IQRs
                                   # (default 1; --quick: 1; the key does not include it)
    fresh_process = true           # each run in a fresh interpreter, peak memory recorded
                                   # (in the same --jobs slots as the shared runs)
    save_trajectories = ["hong-pzcsa"]   # generators whose trajectories figures draw
    figure_scenarios = ["straight"]      # where to save them (default: every scenario)

    robot = "talos"                # also execute every pattern on this robot
                                   # (zmpbench.robots): the multibody columns; [model]
                                   # com_height_m is then the robot's CoM height (its rows
                                   # are skipped without the robots extra)
    swing_clearance_m = 0.05       # with robot: the swing feet's peak height [m] of its
                                   # whole-body evaluation (default 0.05; per [[runs]] too)
    physics = ["open", "admittance"]   # with robot: also execute it in MuJoCo in each of
                                   # these modes (zmpbench.robots.physics): the physics
                                   # columns (skipped without the physics extra;
                                   # unsupported where a stride is out of its reach)

    loop = "stabilizer"            # or "open" (default; "stabilizer" with disturbances),
    k_xi = 3.0                     # "feedback", a list, per [[runs]]; stabilizer gain [1/s]

    [push]                         # push recovery (zmpbench.push): every run becomes one
    directions = ["forward", "backward", "outward", "inward"]   # job per direction and
    phases = ["single", "double"]  # phase (mid single support, mid double support) of
    step = 4                       # this step, each row the largest kick survived
    max_m_s = 2.0                  # (kick_max_m_s), bisected in [0, max_m_s] to
    resolution_m_s = 0.01          # resolution_m_s; needs a closed loop (default
                                   # stabilizer), walks without disturbances; --quick:
                                   # the first direction and the first phase only

    [model]                        # optional cart-table parameters
    com_height_m = 0.814

    [design_model]                 # the model generators are set up with, where it is
    com_height_scale = [0.9, 1.1]  # not [model] (the one they are measured on): its CoM
                                   # height as a ratio of [model]'s (a number or a grid)

    [[runs]]
    generator = "kajita-preview"   # or "*": every registered generator at its defaults
    exclude = ["kajita-2stage"]    # with "*": generators left out (say why in a comment)
    params = { q_e = 1.0 }         # fixed parameters
    grid = { preview_samples = [40, 80, 160] }   # cartesian product
    scenarios = ["straight"]       # optional: overrides the file's scenarios
    robot = "g1"                   # optional: overrides the file's robot (and its height)
    swing_clearance_m = 0.0        # optional: overrides the file's swing clearance [m]
    push = { directions = ["forward"] }   # optional: this run's kicks instead of [push]
                                   # (with robot and physics: the largest kick survived
                                   # in MuJoCo beside the cart-table's, zmpbench.robots.kicks)
    design_model = { com_height_scale = 1.0 }   # optional: overrides [design_model]

    [quick]                        # what --quick runs instead (smoke test)
    scenarios = ["straight:ramped"]
    max_grid_points = 2            # keep the first and last values of each grid
    generators = ["exact"]         # optional: only these generators' runs

    [report]                       # the experiment's section of the report
    builder = "preview-sweep"      # the section that builds it (default: "default")
    subject = "hong-pzcsa"         # what it compares: the builder's keys, below
    compensated = "pzcsa-lpf"

The ``[report]`` table says which section builds the experiment's part of REPORT.md and
what that section compares, so the report code never names a generator; its builders and
their keys are documented in :mod:`zmpbench.report.spec`.

Everything is checked when the file is loaded, before any run starts; an error names the
file, the key and the problem.
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from zmpbench.bench import Job
from zmpbench.errors import ExperimentError, ZmpBenchError
from zmpbench.experiment_keys import design_models_key, scenarios_key, typed
from zmpbench.loopmodes import job_loop, loop_settings
from zmpbench.model import CartTable
from zmpbench.planfiles import plan_file_of
from zmpbench.push import push_loop, push_settings
from zmpbench.report.spec import ReportSpec, parse_report
from zmpbench.robots.options import (
    clearance_key,
    clearance_with_physics,
    physics_key,
    robot_key,
)
from zmpbench.robots.swing import CLEARANCE_M
from zmpbench.runner import preview_beyond

_TOP_KEYS = {
    "title",
    "exclusive",
    "fresh_process",
    "repeats",
    "robot",
    "swing_clearance_m",
    "physics",
    "design_model",
    "description",
    "order",
    "report",
    "scenarios",
    "save_trajectories",
    "figure_scenarios",
    "model",
    "runs",
    "quick",
    "loop",
    "k_xi",
    "push",
}
_RUN_KEYS = {"generator", "params", "grid", "scenarios", "exclude", "loop", "robot"}
_RUN_KEYS |= {"swing_clearance_m", "physics", "push", "design_model"}
_QUICK_KEYS = {"scenarios", "max_grid_points", "generators"}


@dataclass(frozen=True)
class _Generators:
    """The generators known here, as this module needs them."""

    declared: list[str]  # every declared id (built-ins and installed plugins), sorted
    unavailable: dict[str, str]  # id -> why it cannot run here (its runs are skipped)
    get_class: Callable[[str], type | None]  # None: cannot load; unknown id: ZmpBenchError

    def known(self, gid: str) -> bool:
        return gid in self.declared


def _generators() -> _Generators:
    """The one place this module asks the registry."""
    from zmpbench import registry

    specs = registry.specs()
    reasons = {gid: r for gid, s in specs.items() if (r := s.unavailable_reason())}

    def get_class(gid: str) -> type | None:
        declared = registry.spec(gid)
        return None if declared.load_error() else declared.load()

    return _Generators(list(specs), reasons, get_class)


@dataclass
class Experiment:
    """One experiment file: its report metadata and the jobs it expands into.

    report : the checked ``[report]`` table (which section builds the report, and what
        it compares).
    """

    name: str
    path: Path
    title: str
    description: str
    order: int
    report: ReportSpec
    model: CartTable
    exclusive: bool = False
    fresh_process: bool = False
    jobs: list[Job] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)


def find_experiments_dir(explicit: str | Path | None = None) -> Path:
    """The experiments folder: explicit, else ./experiments, else the source checkout's."""
    candidates = (
        [Path(explicit)]
        if explicit
        else [
            Path.cwd() / "experiments",
            Path(__file__).resolve().parent.parent / "experiments",
        ]
    )
    for path in candidates:
        if path.is_dir():
            return path
    raise ExperimentError(
        f"no experiments folder at {candidates[0]}; run from the project root or pass "
        "--experiments DIR"
    )


def experiment_names(directory: Path) -> list[str]:
    return [p.stem for p in sorted(directory.glob("*.toml"))]


def load_experiment(
    path: str | Path, quick: bool = False, trajectory_root: str | Path | None = None
) -> Experiment:
    """Parse and check an experiment file; expand it into jobs."""
    path = Path(path)
    where = path.name

    def fail(key: str, problem: str) -> ExperimentError:
        return ExperimentError(f"{where}: {key}: {problem}")

    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ExperimentError(f"{where}: no such experiment file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"{where}: not valid TOML: {exc}") from None
    for key in data:
        if key not in _TOP_KEYS:
            raise fail(key, f"unknown key; allowed keys: {', '.join(sorted(_TOP_KEYS))}")
    name = path.stem
    title = typed(data, "title", str, name, fail)
    description = typed(data, "description", str, "", fail)
    order = typed(data, "order", int, 100, fail)
    report = parse_report(data.get("report", {}), fail)
    generators = _generators()
    for key, gid in report.generator_ids():
        if not generators.known(gid):
            raise fail(key, f"unknown generator {gid!r}")
    model_params = typed(data, "model", dict, {}, fail)
    try:
        model = CartTable(**model_params)
    except TypeError as exc:
        raise fail("model", str(exc)) from None
    except ZmpBenchError as exc:
        raise fail("model", str(exc)) from None
    base_model = model
    robot, model, robot_skipped = robot_key(data, model_params, model, fail)
    modes = physics_key(data, robot, fail)
    clearance = clearance_key(data, robot, CLEARANCE_M, fail)
    clearance_with_physics(clearance, modes, fail)
    designs = design_models_key(data, model, fail)
    quick_cfg = typed(data, "quick", dict, {}, fail)
    for key in quick_cfg:
        if key not in _QUICK_KEYS:
            raise fail(f"quick.{key}", f"unknown key; allowed: {', '.join(sorted(_QUICK_KEYS))}")
    max_points = typed(quick_cfg, "max_grid_points", int, 2, fail) if quick else None
    quick_generators = typed(quick_cfg, "generators", list, None, fail)
    for gid in quick_generators or []:
        if not generators.known(gid):
            raise fail("quick.generators", f"unknown generator {gid!r}")
    quick_generators = quick_generators if quick else None
    default_scenarios = scenarios_key(
        typed(data, "scenarios", list, ["*"], fail), "scenarios", fail, path.parent
    )
    quick_scenarios = None
    if quick and "scenarios" in quick_cfg:
        quick_scenarios = scenarios_key(
            quick_cfg["scenarios"], "quick.scenarios", fail, path.parent
        )
        default_scenarios = quick_scenarios
    save = set(typed(data, "save_trajectories", list, [], fail))
    for gid in save:
        if not generators.known(gid):
            raise fail("save_trajectories", f"unknown generator {gid!r}")
    figure_scenarios = set(
        scenarios_key(data["figure_scenarios"], "figure_scenarios", fail, path.parent)
        if "figure_scenarios" in data
        else default_scenarios
    )
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise fail("runs", "needs at least one [[runs]] table")

    trajectory_dir = str(Path(trajectory_root) / name / "trajectories") if trajectory_root else None
    exclusive = typed(data, "exclusive", bool, False, fail)
    fresh = typed(data, "fresh_process", bool, False, fail)
    repeats = typed(data, "repeats", int, 1, fail)
    if repeats < 1:
        raise fail("repeats", f"must be at least 1, got {repeats}")
    repeats = 1 if quick else repeats
    try:
        default_loops, k_xi = loop_settings(data)
        pushes = push_settings(data)
    except ZmpBenchError as exc:
        raise fail(*str(exc).split(": ", 1)) from None
    pushes = pushes[:1] if quick else pushes  # --quick: the first direction and phase
    experiment = Experiment(name, path, title, description, order, report, model, exclusive, fresh)
    experiment.skipped += robot_skipped
    lengths: dict[str, int] = {}  # samples of each scenario at the model's period
    for i, spec in enumerate(runs):
        key = f"runs[{i}]"
        if not isinstance(spec, dict):
            raise fail(key, "must be a table")
        for k in spec:
            if k not in _RUN_KEYS:
                raise fail(f"{key}.{k}", f"unknown key; allowed: {', '.join(sorted(_RUN_KEYS))}")
        gen = spec.get("generator")
        if not isinstance(gen, str):
            raise fail(f"{key}.generator", "must be a generator id string")

        def fail_run(k: str, problem: str, key: str = key) -> ExperimentError:
            return fail(f"{key}.{k}", problem)

        params = typed(spec, "params", dict, {}, fail_run)
        run_robot, run_model = robot, model
        if "robot" in spec:
            run_robot, run_model, skipped = robot_key(spec, model_params, base_model, fail_run)
            experiment.skipped += skipped
        run_modes = physics_key(spec, run_robot, fail_run) if "physics" in spec else modes
        run_clearance = clearance_key(spec, run_robot, clearance, fail_run)
        clearance_with_physics(
            run_clearance, run_modes, fail_run if "swing_clearance_m" in spec else fail
        )
        run_designs = (
            design_models_key(spec, run_model, fail_run) if "design_model" in spec else designs
        )
        grid = typed(spec, "grid", dict, {}, fail_run)
        scenarios = default_scenarios
        if "scenarios" in spec and quick_scenarios is None:
            scenarios = scenarios_key(spec["scenarios"], f"{key}.scenarios", fail, path.parent)
        exclude = typed(spec, "exclude", list, [], fail_run)
        try:
            loops = loop_settings(spec)[0] if "loop" in spec else default_loops
            run_pushes = pushes
            if "push" in spec:  # this run's kicks instead of the file's
                run_pushes = push_settings(spec)
                run_pushes = run_pushes[:1] if quick else run_pushes
        except ZmpBenchError as exc:
            raise fail_run(*str(exc).split(": ", 1)) from None
        if gen == "*":
            if params or grid:
                raise fail(
                    key,
                    "generator '*' runs every generator at its defaults; "
                    "it takes no params or grid",
                )
            unknown = [g for g in exclude if g not in generators.declared]
            if unknown:
                raise fail(f"{key}.exclude", f"unknown generator {unknown[0]!r}")
            ids = [g for g in generators.declared if g not in exclude]
        elif exclude:
            raise fail(f"{key}.exclude", "only a generator = '*' run excludes generators")
        else:
            ids = [gen]
        if quick_generators is not None:
            ids = [g for g in ids if g in quick_generators]
        for gid in ids:
            if gid in generators.unavailable:  # still jobs: evaluate records skipped rows
                experiment.skipped.append((gid, generators.unavailable[gid]))
            try:
                cls = generators.get_class(gid)
            except ZmpBenchError as exc:
                raise fail(f"{key}.generator", str(exc)) from None
            known = cls.param_names() if cls else [*params, *grid]  # unloadable: unchecked
            for pname in list(params) + list(grid):
                if pname not in known:
                    raise fail(
                        f"{key}.{'grid' if pname in grid else 'params'}.{pname}",
                        f"{gid!r} has no such parameter; its parameters: {', '.join(known)}",
                    )
            axes = []
            for pname, values in grid.items():
                if not isinstance(values, list) or not values:
                    raise fail(f"{key}.grid.{pname}", "must be a non-empty list of values")
                if max_points is not None and len(values) > max_points:
                    picks = {
                        round(i * (len(values) - 1) / max(1, max_points - 1))
                        for i in range(max_points)
                    }
                    values = [values[i] for i in sorted(picks)]
                axes.append([(pname, v) for v in values])
            for combo in itertools.product(*axes):
                full = {**params, **dict(combo)}
                try:
                    instance = cls(**full) if cls is not None else None
                except ZmpBenchError as exc:
                    raise fail(f"{key} ({gid} {full})", str(exc)) from None
                except TypeError as exc:
                    raise fail(f"{key} ({gid} {full})", f"bad parameter: {exc}") from None
                problem = preview_beyond(instance, gid, scenarios, run_model, lengths)
                if problem:
                    raise fail(f"{key} ({gid} {full})", problem)
                for sc, design, mode, physics, push in itertools.product(
                    scenarios, run_designs, loops, run_modes, run_pushes
                ):
                    try:  # refused before any run: a kick past the end, feedback without it
                        named = instance if gen != "*" else None
                        if push is not None:
                            mode = push_loop(sc, mode, model.dt_s, push)
                        mode = job_loop(sc, mode, model.dt_s, named, gid)
                    except ZmpBenchError as exc:
                        raise fail(f"{key} ({gid} on {sc}, loop {mode!r})", str(exc)) from None
                    experiment.jobs.append(
                        Job(
                            name,
                            sc,
                            gid,
                            full,
                            run_model,
                            trajectory_dir if gid in save and sc in figure_scenarios else None,
                            repeats=repeats,
                            plan_file=plan_file_of(sc),
                            robot=run_robot,
                            swing_clearance_m=run_clearance,
                            design_model=design,
                            loop=mode,
                            k_xi=float(k_xi),
                            fresh_process=experiment.fresh_process,
                            exclusive=experiment.exclusive,
                            physics=physics,
                            push=push,
                        )
                    )
    return experiment
