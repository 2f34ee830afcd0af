"""Footstep plans and the reference ZMP they induce.

A plan is an initial stance (left and right foot) and a sequence of landing footsteps that
alternate feet. Walking phase j has a double-support transfer onto the support foot S_j
followed by single support on S_j while step j swings (S_0 is the initial foot that does
not move first, S_j = step j-1 afterwards). After the last step lands the ZMP transfers to
the midpoint of the last two feet and the robot stands.

Two conventions turn a plan into a reference ZMP sampled every ``dt_s``:

* ``stepped``: the ZMP jumps onto the next support foot when that foot lands (the start of
  double support), as in Kajita et al. 2003 and the seed paper's simulations;
* ``ramped``: the ZMP moves linearly from foot to foot during double support.

Every sample also knows its support polygon: one foot rectangle in single support, the
convex hull of both feet in double support and while standing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from zmpbench.errors import ScenarioError

CONVENTIONS = ("ramped", "stepped")
#: most edges a support polygon has (the hull of two rectangles)
MAX_EDGES = 8


@dataclass(frozen=True)
class Foot:
    """A foot placement: centre (x, y) [m] and yaw [rad]."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


@dataclass(frozen=True)
class Step:
    """One step: where the swing foot lands, and the timing of the phase it swings in.

    single_support_s : time [s] on the support foot while this foot swings.
    double_support_s : transfer time [s] onto the support foot, before the swing.
    pause_s : standing time [s] in double support after this foot lands (0: keep walking).
    """

    foot: Foot
    single_support_s: float = 0.7
    double_support_s: float = 0.1
    pause_s: float = 0.0


@dataclass(frozen=True)
class FootstepPlan:
    """An initial stance and a sequence of steps that alternate feet."""

    left: Foot
    right: Foot
    steps: tuple[Step, ...]
    first_swing: str = "left"
    standing_start_s: float = 2.5
    standing_end_s: float = 2.0
    final_double_support_s: float = 0.1
    foot_length_m: float = 0.2
    foot_width_m: float = 0.1

    def __post_init__(self) -> None:
        if self.first_swing not in ("left", "right"):
            raise ScenarioError(f"first_swing must be 'left' or 'right', got {self.first_swing!r}")
        if len(self.steps) < 1:
            raise ScenarioError("a footstep plan needs at least one step")
        for name in ("standing_start_s", "standing_end_s", "final_double_support_s"):
            _check_duration(name, getattr(self, name), allow_zero=True)
        for name in ("foot_length_m", "foot_width_m"):
            _check_duration(name, getattr(self, name), allow_zero=False)
        for j, step in enumerate(self.steps):
            _check_duration(f"steps[{j}].single_support_s", step.single_support_s, False)
            _check_duration(f"steps[{j}].double_support_s", step.double_support_s, True)
            _check_duration(f"steps[{j}].pause_s", step.pause_s, True)
            for value in (step.foot.x, step.foot.y, step.foot.yaw):
                if not math.isfinite(value):
                    raise ScenarioError(f"steps[{j}].foot has a non-finite coordinate")

    @property
    def support_feet(self) -> list[Foot]:
        """S_0 .. S_{N-1}: the foot the ZMP rests on in each walking phase."""
        first = self.right if self.first_swing == "left" else self.left
        return [first] + [s.foot for s in self.steps[:-1]]

    def duration_s(self) -> float:
        walk = sum(s.single_support_s + s.double_support_s + s.pause_s for s in self.steps)
        return self.standing_start_s + walk + self.final_double_support_s + self.standing_end_s


def _check_duration(name: str, value: float, allow_zero: bool) -> None:
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{name} must be a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ScenarioError(f"{name} must be {bound}, got {value!r}")


def foot_polygon(foot: Foot, length_m: float, width_m: float) -> np.ndarray:
    """Counter-clockwise vertices (4, 2) of a yawed foot rectangle [m]."""
    hl, hw = length_m / 2.0, width_m / 2.0
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    c, s = math.cos(foot.yaw), math.sin(foot.yaw)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + foot.xy


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (v, 2) of points (n, 2) (Andrew's monotone chain)."""
    pts = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in points})
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def halfplanes(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals H (MAX_EDGES, 2) and offsets h (MAX_EDGES,) of a CCW polygon.

    A point z is inside when H z <= h; unused rows are 0 z <= 1 (always true).
    """
    a = np.asarray(polygon, dtype=float)
    if a.shape[0] > MAX_EDGES:
        raise ScenarioError(f"support polygon has {a.shape[0]} edges, at most {MAX_EDGES}")
    edge = np.roll(a, -1, axis=0) - a
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    H = np.zeros((MAX_EDGES, 2))
    h = np.ones(MAX_EDGES)
    H[: a.shape[0]] = normal
    h[: a.shape[0]] = np.einsum("ij,ij->i", normal, a)
    return H, h


class SupportWindow(NamedTuple):
    """Support polygons of a window's samples as half-planes H z <= h.

    H : (preview + 1, MAX_EDGES, 2) unit outward normals; h : (preview + 1, MAX_EDGES) [m].
    """

    H: np.ndarray
    h: np.ndarray


class WindowSource:
    """What a generator may see at tick k: the samples k .. k + preview, copied.

    Past its end the reference holds its last value. At tick k the window is cut from the
    newest plan revision known at k (see :class:`Revision`), so a generator never sees a
    change before it is announced. Windows are gathered with clipped indices rather than
    from padded copies, to keep a long walk's memory at one copy of its arrays.
    """

    def __init__(self, reference: Reference, preview: int, support: bool = False) -> None:
        self.preview = preview
        self._offsets = np.arange(preview + 1)
        self._last = reference.n - 1
        revisions = reference.revisions()
        self._starts = [r.known_from for r in revisions]
        self._zmp = [r.zmp for r in revisions]
        self._support = [r.halfplanes() for r in revisions] if support else []

    def _revision(self, k: int) -> int:
        i = len(self._starts) - 1
        while self._starts[i] > k:
            i -= 1
        return i

    def _index(self, k: int) -> np.ndarray | slice:
        if k + self.preview <= self._last:
            return slice(k, k + self.preview + 1)
        return np.minimum(self._offsets + k, self._last)

    def zmp(self, k: int) -> np.ndarray:
        """(preview + 1, 2) reference ZMP of ticks k .. k + preview [m], as known at k."""
        return self._zmp[self._revision(k)][self._index(k)].copy()

    def support(self, k: int) -> SupportWindow:
        H, h = self._support[self._revision(k)]
        index = self._index(k)
        return SupportWindow(H[index].copy(), h[index].copy())


@dataclass(frozen=True)
class Revision:
    """The plan as known from tick ``known_from`` on: its ZMP (n, 2) and support polygons."""

    known_from: int
    zmp: np.ndarray
    polygons: list[np.ndarray]
    polygon_index: np.ndarray | None

    def halfplanes(self) -> tuple[np.ndarray, np.ndarray]:
        if self.polygon_index is None:
            raise ScenarioError("this reference has no support polygons")
        planes = [halfplanes(p) for p in self.polygons]
        H = np.stack([p[0] for p in planes])[self.polygon_index]
        h = np.stack([p[1] for p in planes])[self.polygon_index]
        return H, h


@dataclass
class Reference:
    """A reference ZMP trajectory sampled at ``dt_s``, with its support polygons.

    t : (n,) sample times [s]; zmp : (n, 2) reference ZMP [m];
    polygons : counter-clockwise vertex arrays (v, 2) [m]; polygon_index : (n,) index into
    ``polygons`` of each sample's support polygon, or None when unknown (a CSV reference);
    x0 : (3, 2) initial CoM state [c, c', c''] per axis (default: at rest above zmp[0]).
    earlier : plans known before this one (replanning): each :class:`Revision` holds the
    plan as known from its tick on; ``zmp`` and ``polygons`` are the executed plan, known
    from the tick after the last earlier revision's span (``announced_at``).
    """

    name: str
    dt_s: float
    zmp: np.ndarray
    polygons: list[np.ndarray] = field(default_factory=list)
    polygon_index: np.ndarray | None = None
    plan: FootstepPlan | None = None
    convention: str | None = None
    x0: np.ndarray | None = None
    earlier: tuple[Revision, ...] = ()
    announced_at: int = 0

    def __post_init__(self) -> None:
        zmp = np.asarray(self.zmp, dtype=float)
        if zmp.ndim != 2 or zmp.shape[1] != 2:
            raise ScenarioError(f"reference ZMP must have shape (n, 2), got {zmp.shape}")
        if zmp.shape[0] < 3:
            raise ScenarioError(f"reference ZMP needs at least 3 samples, got {zmp.shape[0]}")
        if not np.all(np.isfinite(zmp)):
            bad = int(np.argwhere(~np.isfinite(zmp))[0, 0])
            raise ScenarioError(f"reference ZMP has a non-finite value at sample {bad}")
        zmp.setflags(write=False)
        self.zmp = zmp
        if self.x0 is None:
            self.x0 = np.zeros((3, 2))
            self.x0[0] = zmp[0]
        self.x0 = np.asarray(self.x0, dtype=float)
        if self.x0.shape != (3, 2) or not np.all(np.isfinite(self.x0)):
            raise ScenarioError(f"initial CoM state must be a finite (3, 2) array, got {self.x0}")

    @property
    def n(self) -> int:
        return self.zmp.shape[0]

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n) * self.dt_s

    @property
    def standing_samples(self) -> int:
        """Number of leading samples equal to zmp[0] (the reference's first change)."""
        moved = np.any(np.abs(self.zmp - self.zmp[0]) > 1e-12, axis=1)
        return int(np.argmax(moved)) if moved.any() else self.n

    def revisions(self) -> list[Revision]:
        """Every version of the plan with the tick it is known from, oldest first."""
        final = Revision(self.announced_at, self.zmp, self.polygons, self.polygon_index)
        return [*self.earlier, final]

    def known_zmp(self, k: int) -> np.ndarray:
        """The whole reference ZMP (n, 2) as known at tick k (what an offline method gets)."""
        known = [r for r in self.revisions() if r.known_from <= k]
        return known[-1].zmp

    def support_halfplanes(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-sample support polygons as half-planes: H (n, MAX_EDGES, 2), h (n, MAX_EDGES)."""
        if self.polygon_index is None:
            raise ScenarioError(f"reference {self.name!r} has no support polygons")
        return self.revisions()[-1].halfplanes()

    def window_source(self, preview: int, support: bool = False) -> WindowSource:
        """The windows a generator with this preview sees, tick by tick."""
        return WindowSource(self, preview, support)

    def with_initial_state(self, x0: np.ndarray, name: str | None = None) -> Reference:
        """A copy of this reference starting from another CoM state (3, 2)."""
        return replace(self, x0=np.asarray(x0, dtype=float), name=name or self.name)


def build_reference(
    plan: FootstepPlan, dt_s: float = 0.005, convention: str = "ramped", name: str = "custom"
) -> Reference:
    """Sample the reference ZMP and support polygons of a footstep plan."""
    if convention not in CONVENTIONS:
        raise ScenarioError(f"unknown convention {convention!r}; use one of {CONVENTIONS}")
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ScenarioError(f"dt_s must be positive, got {dt_s!r}")
    fl, fw = plan.foot_length_m, plan.foot_width_m

    def poly(*feet: Foot) -> np.ndarray:
        if len(feet) == 1:
            return foot_polygon(feet[0], fl, fw)
        return convex_hull(np.vstack([foot_polygon(f, fl, fw) for f in feet]))

    # Phases: (duration, start ZMP, end ZMP, polygon); ramps only in double support.
    mid0 = (plan.left.xy + plan.right.xy) / 2.0
    phases: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, bool]] = []
    phases.append((plan.standing_start_s, mid0, mid0, poly(plan.left, plan.right), False))
    current = mid0
    previous_feet: tuple[Foot, ...] = (plan.left, plan.right)
    support = plan.support_feet
    for j, step in enumerate(plan.steps):
        s_j = support[j]
        ds_poly = poly(*previous_feet) if j == 0 else poly(support[j - 1], s_j)
        phases.append((step.double_support_s, current, s_j.xy, ds_poly, True))
        phases.append((step.single_support_s, s_j.xy, s_j.xy, poly(s_j), False))
        current = s_j.xy
        if step.pause_s > 0 and j < len(plan.steps) - 1:
            mid = (s_j.xy + step.foot.xy) / 2.0
            both = poly(s_j, step.foot)
            phases.append((step.double_support_s, current, mid, both, True))
            phases.append((step.pause_s, mid, mid, both, False))
            current = mid
    last = plan.steps[-1].foot
    end_mid = (support[-1].xy + last.xy) / 2.0
    end_poly = poly(support[-1], last)
    phases.append((plan.final_double_support_s, current, end_mid, end_poly, True))
    phases.append((plan.standing_end_s, end_mid, end_mid, end_poly, False))

    edges = np.rint(np.cumsum([0.0] + [p[0] for p in phases]) / dt_s).astype(int)
    n = int(edges[-1]) + 1
    zmp = np.empty((n, 2))
    polygon_index = np.empty(n, dtype=int)
    polygons: list[np.ndarray] = []
    for i, (_, start, end, polygon, is_transfer) in enumerate(phases):
        k0, k1 = int(edges[i]), int(edges[i + 1])
        if k1 <= k0:
            continue
        polygons.append(polygon)
        polygon_index[k0:k1] = len(polygons) - 1
        if is_transfer and convention == "ramped":
            s = (np.arange(k0, k1) - k0)[:, None] / (k1 - k0)
            zmp[k0:k1] = start + s * (end - start)
        elif is_transfer:
            zmp[k0:k1] = end
        else:
            zmp[k0:k1] = start
    zmp[-1] = phases[-1][2]
    polygon_index[-1] = len(polygons) - 1
    return Reference(
        name=name,
        dt_s=dt_s,
        zmp=zmp,
        polygons=polygons,
        polygon_index=polygon_index,
        plan=plan,
        convention=convention,
    )


# ---------------------------------------------------------------------------------------
# Named scenarios
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ScenarioSpec:
    """A named, versioned footstep plan; ``original`` is the plan known before a replan."""

    name: str
    version: int
    description: str
    make_plan: Callable[[], FootstepPlan]
    original: Callable[[], FootstepPlan] | None = None


SCENARIOS: dict[str, ScenarioSpec] = {}

#: lead time [s] of a replanning scenario named without '@LEAD'
DEFAULT_LEAD_S = 1.0


def scenario(name: str, version: int, description: str, original=None):
    """Register a footstep-plan factory as a named, versioned scenario.

    original : for an online-replanning scenario, the factory of the plan that is known
    until the change is announced (the registered plan is the one executed).
    """

    def decorator(func: Callable[[], FootstepPlan]) -> Callable[[], FootstepPlan]:
        SCENARIOS[name] = ScenarioSpec(name, version, description, func, original)
        return func

    return decorator


#: perturbations of the initial CoM state (robustness variants, 'NAME+push')
PERTURBATIONS: dict[str, tuple[str, np.ndarray]] = {
    "push": (
        "CoM velocity +0.1 m/s forward and sideways at the start",
        np.array([[0.0, 0.0], [0.1, 0.1], [0.0, 0.0]]),
    ),
    "offset": (
        "CoM 2 cm off the initial ZMP in x and y, at rest",
        np.array([[0.02, 0.02], [0.0, 0.0], [0.0, 0.0]]),
    ),
}


def straight_steps(
    n_steps: int,
    stride_m: float = 0.3,
    width_m: float = 0.2,
    single_support_s: float = 0.7,
    double_support_s: float = 0.1,
) -> FootstepPlan:
    """A straight walk: left foot first, footprints ``stride_m`` apart, closing step last."""
    half = width_m / 2.0
    steps = []
    for j in range(1, n_steps + 1):
        side = half if j % 2 == 1 else -half
        x = stride_m * min(j, n_steps - 1)
        steps.append(Step(Foot(x, side), single_support_s, double_support_s))
    return FootstepPlan(Foot(0.0, half), Foot(0.0, -half), tuple(steps))


@scenario("straight", 1, "10 steps straight ahead, 0.3 m stride, 0.2 m width, 0.8 s per step")
def _straight() -> FootstepPlan:
    return straight_steps(10)


@scenario("paper-500s", 1, "a 500 s straight walk (620 steps of 0.3 m, 0.8 s), as in the seed")
def _paper_500s() -> FootstepPlan:
    return straight_steps(620)


@scenario("side-step", 1, "8 steps sideways to the left, 0.15 m per pair of steps, 0.8 s")
def _side_step() -> FootstepPlan:
    steps = []
    y_left, y_right = 0.1, -0.1
    for j in range(1, 9):
        if j % 2 == 1:
            y_left += 0.15
            steps.append(Step(Foot(0.0, y_left)))
        else:
            y_right += 0.15
            steps.append(Step(Foot(0.0, y_right)))
    return FootstepPlan(Foot(0.0, 0.1), Foot(0.0, -0.1), tuple(steps))


@scenario("turn", 1, "10 steps on a 1.5 m radius left turn, feet yawed along the arc")
def _turn() -> FootstepPlan:
    radius, half = 1.5, 0.1
    dtheta = 0.3 / radius
    steps = []
    for j in range(1, 11):
        theta = dtheta * min(j, 9)
        side = half if j % 2 == 1 else -half
        cx, cy = radius * math.sin(theta), radius * (1.0 - math.cos(theta))
        steps.append(Step(Foot(cx - side * math.sin(theta), cy + side * math.cos(theta), theta)))
    return FootstepPlan(Foot(0.0, half), Foot(0.0, -half), tuple(steps))


@scenario("stop-and-go", 1, "5 steps, a 1.5 s stop in double support, 5 more steps")
def _stop_and_go() -> FootstepPlan:
    plan = straight_steps(11)
    steps = list(plan.steps)
    steps[4] = replace(steps[4], pause_s=1.5)
    return replace(plan, steps=tuple(steps))


@scenario(
    "variable-timing",
    1,
    "10 straight steps whose single (0.5-0.9 s) and double support (0.05-0.25 s) durations vary",
)
def _variable_timing() -> FootstepPlan:
    single = (0.7, 0.5, 0.9, 0.6, 0.8, 0.5, 0.9, 0.7, 0.6, 0.8)
    double = (0.1, 0.05, 0.2, 0.1, 0.25, 0.05, 0.15, 0.1, 0.2, 0.1)
    plan = straight_steps(10)
    steps = tuple(
        replace(s, single_support_s=a, double_support_s=b)
        for s, a, b in zip(plan.steps, single, double, strict=True)
    )
    return replace(plan, steps=steps)


def _shift_steps(
    plan: FootstepPlan, first: int, dx: float = 0.0, dy: float = 0.0, last: int | None = None
) -> FootstepPlan:
    """The plan with steps first..last (default: to the end) moved by (dx, dy) [m]."""
    steps = list(plan.steps)
    for j in range(first, len(steps) if last is None else last + 1):
        foot = steps[j].foot
        steps[j] = replace(steps[j], foot=replace(foot, x=foot.x + dx, y=foot.y + dy))
    return replace(plan, steps=tuple(steps))


@scenario(
    "replan-longer",
    1,
    "straight; the 5th step becomes 0.15 m longer (later steps follow), "
    "announced L s before the reference changes",
    original=_straight,
)
def _replan_longer() -> FootstepPlan:
    return _shift_steps(straight_steps(10), 4, dx=0.15)


@scenario(
    "replan-shorter",
    1,
    "straight; the 5th step becomes 0.15 m shorter (later steps "
    "follow), announced L s before the reference changes",
    original=_straight,
)
def _replan_shorter() -> FootstepPlan:
    return _shift_steps(straight_steps(10), 4, dx=-0.15)


@scenario(
    "replan-sideways",
    1,
    "straight; the 5th footprint moves 0.1 m outward, announced L s before the reference changes",
    original=_straight,
)
def _replan_sideways() -> FootstepPlan:
    return _shift_steps(straight_steps(10), 4, dy=0.1, last=4)


@dataclass(frozen=True)
class ScenarioId:
    """A parsed scenario id: NAME[-vN][:CONVENTION][+PERTURBATION][@LEAD_S]."""

    name: str
    convention: str = "ramped"
    perturbation: str | None = None
    lead_s: float | None = None

    def __str__(self) -> str:
        text = f"{self.name}-v{SCENARIOS[self.name].version}:{self.convention}"
        if self.perturbation:
            text += f"+{self.perturbation}"
        if self.lead_s is not None:
            text += f"@{self.lead_s:g}"
        return text


def parse_scenario(spec: str) -> ScenarioId:
    """Parse and check 'NAME[-vN][:CONVENTION][+PERTURBATION][@LEAD_S]'."""
    rest, at, lead_text = spec.partition("@")
    rest, plus, perturbation = rest.partition("+")
    name, convention = parse_scenario_id(rest)
    if plus and perturbation not in PERTURBATIONS:
        raise ScenarioError(
            f"unknown perturbation {perturbation!r} in {spec!r}; known: {', '.join(PERTURBATIONS)}"
        )
    replans = SCENARIOS[name].original is not None
    lead = None
    if at:
        if not replans:
            raise ScenarioError(f"{spec!r}: '@LEAD' is for replanning scenarios only")
        try:
            lead = float(lead_text)
        except ValueError:
            raise ScenarioError(f"{spec!r}: lead time {lead_text!r} is not a number") from None
        if not (math.isfinite(lead) and lead >= 0):
            raise ScenarioError(f"{spec!r}: lead time must be >= 0 s, got {lead_text}")
    elif replans:
        lead = DEFAULT_LEAD_S
    return ScenarioId(name, convention, perturbation or None, lead)


def parse_scenario_id(spec: str) -> tuple[str, str]:
    """Split 'NAME[-vN][:CONVENTION]' into (name, convention); check name and version."""
    name, _, convention = spec.partition(":")
    convention = convention or "ramped"
    if convention not in CONVENTIONS:
        raise ScenarioError(
            f"unknown convention {convention!r} in scenario {spec!r}; use one of {CONVENTIONS}"
        )
    version = None
    if name not in SCENARIOS and "-v" in name:
        base, _, v = name.rpartition("-v")
        if v.isdigit():
            name, version = base, int(v)
    if name not in SCENARIOS:
        known = ", ".join(sorted(SCENARIOS))
        raise ScenarioError(f"unknown scenario {spec!r}; known scenarios: {known}")
    if version is not None and version != SCENARIOS[name].version:
        raise ScenarioError(
            f"scenario {name!r} is at version {SCENARIOS[name].version}, not {version}"
        )
    return name, convention


def get_scenario(spec: str, dt_s: float = 0.005) -> Reference:
    """Build a named scenario: 'straight', 'turn:stepped', 'straight-v1:ramped',
    'straight+push', 'replan-longer:stepped@0.5'."""
    sid = parse_scenario(spec)
    entry = SCENARIOS[sid.name]
    ref = build_reference(entry.make_plan(), dt_s, sid.convention, str(sid))
    if entry.original is not None:
        known = build_reference(entry.original(), dt_s, sid.convention)
        if known.n != ref.n:
            raise ScenarioError(f"{sid.name}: a replan must keep the walk's timing")
        changed = np.any(np.abs(known.zmp - ref.zmp) > 1e-12, axis=1)
        changed |= np.array(
            [
                not np.array_equal(known.polygons[a], ref.polygons[b])
                for a, b in zip(known.polygon_index, ref.polygon_index, strict=True)
            ]
        )
        first_change = int(np.argmax(changed))
        ref.announced_at = max(0, first_change - int(round(sid.lead_s / dt_s)))
        ref.earlier = (Revision(0, known.zmp, known.polygons, known.polygon_index),)
    if sid.perturbation:
        ref.x0 = ref.x0 + PERTURBATIONS[sid.perturbation][1]
    return ref


def all_scenario_ids(replanning: bool = False) -> Iterator[str]:
    """Every named scenario in both conventions ('*' in an experiment file).

    replanning : also the online-replanning scenarios (at the default lead time); they
    have their own experiment, and an offline method's error on them is the change itself.
    """
    for name, entry in SCENARIOS.items():
        if entry.original is not None and not replanning:
            continue
        lead = DEFAULT_LEAD_S if entry.original is not None else None
        for convention in CONVENTIONS:
            yield str(ScenarioId(name, convention, None, lead))


def reference_from_array(
    t: Sequence[float] | np.ndarray, zmp: np.ndarray, name: str = "csv", rtol: float = 1e-6
) -> Reference:
    """A reference from samples (t (n,), zmp (n, 2)); the time step must be uniform."""
    t = np.asarray(t, dtype=float)
    zmp = np.asarray(zmp, dtype=float)
    if t.ndim != 1 or t.shape[0] != zmp.shape[0]:
        raise ScenarioError(f"t has {t.shape[0]} samples but zmp has {zmp.shape[0]}")
    if t.shape[0] < 3:
        raise ScenarioError(f"a reference needs at least 3 samples, got {t.shape[0]}")
    if not np.all(np.isfinite(t)):
        raise ScenarioError(
            f"time column has a non-finite value at row {int(np.argmax(~np.isfinite(t)))}"
        )
    steps = np.diff(t)
    dt = float(np.median(steps))
    if dt <= 0 or np.any(np.abs(steps - dt) > rtol * max(dt, 1.0) + 1e-9):
        bad = int(np.argmax(np.abs(steps - dt) > rtol * max(dt, 1.0) + 1e-9))
        raise ScenarioError(
            f"time step is not uniform: t[{bad + 1}] - t[{bad}] = {steps[bad]:.6g} s, "
            f"median {dt:.6g} s"
        )
    return Reference(name=name, dt_s=dt, zmp=zmp)
