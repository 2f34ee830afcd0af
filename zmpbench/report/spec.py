"""The ``[report]`` table of an experiment file, checked: which section builds the report
and what it compares.

The report code never names a generator: a section's baseline, its subject, the pairs it
compares and whose saved trajectories draw its figures are read from here. The whole
experiment-file format, this table included, is documented in docs/experiments.md; which
keys a builder reads is declared in :data:`zmpbench.report.sections.SECTIONS`. This module imports
neither pandas nor matplotlib, so experiment files are checked cheaply when loaded.

The ``[report]`` table says which section builds the experiment's part of REPORT.md and
what that section compares, so the report code never names a generator. ``builder`` is
one of :data:`zmpbench.report.sections.SECTIONS`; each builder reads the keys listed
for it (``*``: required) and any other key is an error:

=============  ===================================================================
builder        keys
=============  ===================================================================
default        (none)
overview       baseline*
paper          subject*, compensated, ablation, baseline, zoom_s
preview-sweep  subject*, compensated*
mpc            subject*, baseline*, sweep, backend, reference_backend, anchor_backends,
               figure_params
replanning     (none)
robustness     (none)
timing         baseline*
memory         (none)
peers          pairs, solve_every_tick
multibody      subject*, compensated*, baseline
physics        subject, compensated
model-error    (none)
mechanisms     subject*, compensated*, servo, baseline
effort         baseline
sigma-sweep    sweep*, baseline
push-recovery  subject, baseline, stepping
noise-delay    (none)
=============  ===================================================================

The keys (generator ids are checked against the registry):

- ``baseline`` (generator id): what the CoM error is measured against (the runs measure
  it against the exact solution); named in prose and captions, left out of plots where
  its own error is zero by definition; in ``multibody`` the pattern whose multibody
  error is the common mode removed before ranking.
- ``subject`` (generator id): the generator the section is about: in ``paper`` the PZCSA
  whose order m, error identity table and Figs. 3-4 are shown; in ``preview-sweep`` the
  uncompensated method; in ``mpc`` the MPC named in the figure titles; in ``multibody``
  the cart-table method the two-stage correction starts from; in ``physics`` the
  generator whose saved runs its figures draw first; in ``push-recovery`` the
  constraint-aware MPC whose claim (Wieber 2006) is checked in feedback mode against
  the ``baseline``, the preview control.
- ``stepping`` (generator id): in ``push-recovery`` the generator that places its own
  footsteps (Herdt 2010), whose largest kicks in feedback mode are compared with the
  best of every fixed-footstep method in any mode.
- ``compensated`` (generator id): the subject's compensated variant, compared with it
  (``paper``: prose and Fig. 5; ``preview-sweep``: prose; ``multibody``: the two-stage
  correction, whose gain over the subject is shown; ``physics``: compared apart from the
  cart-table generators).
- ``ablation`` (generator id): an ablation of the compensation, quoted alongside.
- ``zoom_s`` (number [s]): the centre of the zoomed Figs. 4-5 where the walk holds the
  zoom window; otherwise (and by default) 70 % of the walk.
- ``sweep`` (parameter name): the runs that set it form a sweep (``mpc``: the horizon).
- ``servo`` (generator id): a servo whose push response its gains (extra ``Gx``) explain.
- ``backend`` (parameter name): the runs that set it compare QP back ends;
  ``reference_backend`` (its value the others' per-tick time is divided by) and
  ``anchor_backends`` (list: values whose saved CoM the others are compared with, the
  first one saved wins).
- ``figure_params`` (table): the runs whose parameters include these draw the section's
  trajectory figures (from ``save_trajectories``).
- ``[[report.pairs]]`` (array of tables): ``ours`` and ``peer`` (generator ids) compared
  on the scenarios both ran; ``time = "compute"`` (whole run) or ``"solve"`` (one QP
  solve); ``peer_params`` (optional table) selects the peer's runs whose parameters
  include these, and is shown in its label.
- ``solve_every_tick`` (list of generator ids): generators that solve one QP per tick,
  whose per-solve time is their per-tick time.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from zmpbench.report.sections import SECTIONS

#: builds the error for a key ("report.subject") and a problem; raised by the caller
Fail = Callable[[str, str], Exception]

#: what a pair compares: the total compute of a run, or the time of one QP solve
PAIR_TIMES = ("compute", "solve")


@dataclass(frozen=True)
class PeerPair:
    """Two generators compared on the scenarios both ran (``[[report.pairs]]``).

    ours : the generator whose ratios are reported (ratio < 1: ours is smaller).
    peer : the generator it is set against.
    peer_params : selects the peer's runs whose parameters include these; shown in its
        label (a ``preview_samples`` as its window in seconds).
    time : ``"compute"`` (whole run, [ms]) or ``"solve"`` (one QP solve, [us]).
    """

    ours: str
    peer: str
    time: str
    peer_params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ReportSpec:
    """What one experiment's report section is built by and compares.

    Every field but ``builder`` is optional here; a builder's required keys are checked
    by :func:`parse_report`. Generator ids are checked against the registry by the
    experiment loader (:meth:`generator_ids`).
    """

    builder: str = "default"
    #: the reference the CoM error is measured against (named in prose and captions)
    baseline: str | None = None
    #: the generator the section is about (its parameters, identity table, figures)
    subject: str | None = None
    #: the subject's compensated variant, compared with it
    compensated: str | None = None
    #: a generator that places its own footsteps, compared with every fixed-footstep one
    stepping: str | None = None
    #: an ablation of the compensation, quoted alongside
    ablation: str | None = None
    #: a state-feedback servo whose answer to a push its gains (extra ``Gx``) explain
    servo: str | None = None
    #: the centre of the zoomed figures [s], where the walk is long enough to hold it
    zoom_s: float | None = None
    #: the parameter a sweep varies (its runs are those that set it)
    sweep: str | None = None
    #: the parameter naming a QP back end (its runs are those that set it)
    backend: str | None = None
    #: the back end the others' per-tick time is divided by
    reference_backend: str | None = None
    #: back ends the others' CoM is compared with, first saved one wins
    anchor_backends: tuple[str, ...] = ()
    #: runs whose parameters include these draw the trajectory figures
    figure_params: Mapping[str, Any] | None = None
    #: pairs compared by their ratios
    pairs: tuple[PeerPair, ...] = ()
    #: generators that solve one QP per tick: their per-solve time is their tick time
    solve_every_tick: tuple[str, ...] = ()

    def generator_ids(self) -> list[tuple[str, str]]:
        """(key, generator id) of every generator the table names, for checking."""
        out = [
            (f"report.{key}", value)
            for key in ("baseline", "subject", "compensated", "ablation", "servo", "stepping")
            if (value := getattr(self, key)) is not None
        ]
        for i, pair in enumerate(self.pairs):
            out += [(f"report.pairs[{i}].ours", pair.ours), (f"report.pairs[{i}].peer", pair.peer)]
        out += [(f"report.solve_every_tick[{i}]", g) for i, g in enumerate(self.solve_every_tick)]
        return out


def parse_report(table: object, fail: Fail) -> ReportSpec:
    """Check an experiment's ``[report]`` table and return its spec.

    Raises ``fail(key, problem)`` for a table that is not one, an unknown builder, a key
    the builder does not read, a missing required key or a value of the wrong type.
    """
    if not isinstance(table, dict):
        raise fail("report", f'must be a table ([report] builder = "..."), got {table!r}')
    builder = _typed(table.get("builder", "default"), str, "a string", "report.builder", fail)
    if builder not in SECTIONS:
        raise fail("report.builder", f"unknown builder {builder!r}; known: {', '.join(SECTIONS)}")
    section = SECTIONS[builder]
    allowed = ("builder", *section.keys)
    for key in table:
        if key not in allowed:
            raise fail(
                f"report.{key}",
                f"unknown key for builder {builder!r}; its keys: {', '.join(allowed)}",
            )
    for key in section.required:
        if key not in table:
            raise fail(f"report.{key}", f"builder {builder!r} needs this key")
    values: dict[str, Any] = {}
    for key, value in table.items():
        where = f"report.{key}"
        if key == "zoom_s":
            values[key] = float(_typed(value, (int, float), "a number [s]", where, fail))
        elif key in ("anchor_backends", "solve_every_tick"):
            values[key] = tuple(_strings(value, where, fail))
        elif key == "figure_params":
            values[key] = dict(_typed(value, dict, "a table of parameters", where, fail))
        elif key == "pairs":
            items = _typed(value, list, "an array of tables [[report.pairs]]", where, fail)
            values[key] = tuple(_pair(p, f"{where}[{i}]", fail) for i, p in enumerate(items))
        else:
            values[key] = _typed(value, str, "a string", where, fail)
    return ReportSpec(**values)


def _pair(table: object, where: str, fail: Fail) -> PeerPair:
    table = _typed(table, dict, "a table", where, fail)
    keys = ("ours", "peer", "time", "peer_params")
    for key in table:
        if key not in keys:
            raise fail(f"{where}.{key}", f"unknown key; allowed: {', '.join(keys)}")
    for key in ("ours", "peer", "time"):
        if key not in table:
            raise fail(f"{where}.{key}", "missing")
        _typed(table[key], str, "a string", f"{where}.{key}", fail)
    if table["time"] not in PAIR_TIMES:
        raise fail(f"{where}.time", f"must be one of {', '.join(PAIR_TIMES)}")
    params = _typed(table.get("peer_params", {}), dict, "a table", f"{where}.peer_params", fail)
    return PeerPair(table["ours"], table["peer"], table["time"], dict(params))


def _typed(value: Any, kind: type | tuple[type, ...], what: str, where: str, fail: Fail) -> Any:
    if isinstance(value, bool) or not isinstance(value, kind):
        raise fail(where, f"must be {what}, got {value!r}")
    return value


def _strings(value: Any, where: str, fail: Fail) -> list[str]:
    items = _typed(value, list, "a list of strings", where, fail)
    if not all(isinstance(item, str) for item in items):
        raise fail(where, f"must be a list of strings, got {value!r}")
    return items


class ReportedExperiment(Protocol):
    """What the report reads of an experiment (:class:`zmpbench.experiments.Experiment`)."""

    @property
    def name(self) -> str: ...

    @property
    def title(self) -> str: ...

    @property
    def description(self) -> str: ...

    @property
    def order(self) -> int: ...

    @property
    def report(self) -> ReportSpec: ...
