"""The generator interface: what every walking pattern generator implements.

A generator turns a reference ZMP into a CoM trajectory of the cart-table model. It is
configured by keyword arguments only, each checked (:mod:`zmpbench.params`) and stored
unchanged as ``self.<name>`` (``get_params()`` reads them back), given its optional
packages by ``import_dependencies`` (timed apart), prepared for a model by ``setup`` and
then driven by the runner:

* an :class:`OnlineGenerator` is reset to an initial state and called once per control
  tick with the reference window [k, k + preview] (``preview + 1`` rows), where
  ``preview = generator.preview(model)``; the runner cuts the window, so a generator never
  sees further than it declares;
* an :class:`OfflineGenerator` receives the whole reference once.

What a generator receives besides the reference is declared once, by the class (or by an
instance from its parameters, in ``__init__``), in ``receives``: a frozenset of
:data:`INPUTS` names, each handed over as a keyword argument of ``step`` or ``solve``:

* ``"support"``: ``support=`` the :class:`zmpbench.reference.SupportWindow` of the
  window's samples (online);
* ``"plan"``: ``plan=`` the :class:`zmpbench.plans.FootstepPlan` known at tick k (online:
  at every tick; offline: at the start), or None where the reference has none;
* ``"state"``: ``state=`` the measured CoM state (3, 2) of the plant in the closed loop's
  ``feedback`` mode, None in open loop (online only). A generator implements feedback
  if and only if it receives ``"state"`` (``docs/methods.md#feedback-contract``).

The drivers (:mod:`zmpbench.runner`, :mod:`zmpbench.loop`) read the declaration once per
run. The older flags ``needs_support = True`` (online) and ``needs_plan = True``
(offline), set on a class or on an instance, still work: they read and write
``receives``.

The names of the interface (``preview``, ``setup``, ``extras``, ``requires``, ...) are
reserved: a constructor parameter with one of them is refused when the class is defined,
so a parameter can never shadow the interface. Generators are declared to the registry
by id and entry point (:mod:`zmpbench.registry`), never here.
"""

from __future__ import annotations

import abc
import inspect
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from zmpbench.model import CartTable
from zmpbench.optional import import_optional

#: public names of the three interface classes (filled below, once they exist)
_INTERFACE: frozenset[str] = frozenset()
#: the kinds of a zero by construction (``zero_by_construction``): "definition", a
#: tautology of how the output is defined (an emitted c'' defined as w^2 (c - p_ref));
#: "exact solution", a property of the solution (the exact inverse's ZMP)
ZERO_KINDS = ("definition", "exact solution")


def zero_kinds(declared: Mapping[str, str] | Sequence[str]) -> dict[str, str]:
    """A ``zero_by_construction`` declaration as metric -> kind ("" for a metric declared
    without a kind, the tuple form); ValueError for a kind not in :data:`ZERO_KINDS`."""
    out = dict(declared) if isinstance(declared, Mapping) else dict.fromkeys(declared, "")
    for metric, kind in out.items():
        if kind and kind not in ZERO_KINDS:
            raise ValueError(
                f"zero_by_construction[{metric!r}]: unknown kind {kind!r}; known: "
                + ", ".join(ZERO_KINDS)
            )
    return out


#: what a generator may receive besides the reference window (``Generator.receives``)
INPUTS = frozenset({"support", "plan", "state"})
#: of those, what an online and an offline generator may receive
ONLINE_INPUTS = INPUTS
OFFLINE_INPUTS = frozenset({"plan"})
#: the legacy flags and the input each stands for
_LEGACY_FLAGS = {"needs_support": "support", "needs_plan": "plan"}


def _checked_inputs(owner: str, value: Any, allowed: frozenset[str]) -> frozenset[str]:
    """``value`` as a frozenset of input names, each in ``allowed`` (else TypeError)."""
    if isinstance(value, str):
        raise TypeError(f"{owner}: receives must be a set of names, not the string {value!r}")
    names = frozenset(value)
    unknown = sorted(names - allowed)
    if unknown:
        raise TypeError(
            f"{owner}: receives {unknown[0]!r}, which it cannot; choose from {sorted(allowed)}"
        )
    return names


class Generator(abc.ABC):
    """Base class of every walking pattern generator."""

    #: one-line description shown by ``zmpbench list`` (default: the docstring's first line)
    description: ClassVar[str] = ""
    #: top-level modules the generator imports when it runs, checked with
    #: ``importlib.util.find_spec`` (never imported) before a run; a missing one makes the
    #: generator unavailable here and its runs ``skipped``
    requires: ClassVar[tuple[str, ...]] = ()
    #: how to install ``requires``, shown with the reason, e.g.
    #: ``zmpbench.optional.install_hint("peers")``
    install_hint: ClassVar[str] = ""
    #: metrics the method makes zero by construction, not by measurement ("zmp": model
    #: ZMP, "zmp_claimed", "com": CoM error against the exact solution), each with its
    #: kind (:data:`ZERO_KINDS`), e.g. ``{"zmp": "definition"}``; a tuple of metrics
    #: declares no kind. Written into each run's extras, and reports show them as such
    #: (docs/methods.md#metrics)
    zero_by_construction: ClassVar[Mapping[str, str] | tuple[str, ...]] = ()
    #: what ``step``/``solve`` receives besides the reference, as keyword arguments (see
    #: the module docstring and :data:`INPUTS`); a class default, an instance may set its
    #: own from its parameters in ``__init__``
    receives: frozenset[str] = frozenset()
    #: the inputs this kind of generator may receive
    _allowed_inputs: ClassVar[frozenset[str]] = INPUTS
    #: True for a generator that places its own footsteps (``mpc-stepping``): it has
    #: ``support_polygon(k)``, the CCW vertices (v, 2) [m] of the feet it has put in
    #: contact at tick k (called after its call of tick k), and in the closed loop's
    #: feedback mode the plant holds the applied ZMP in those feet instead of the
    #: reference's (docs/methods.md#mpc-stepping)
    places_footsteps: ClassVar[bool] = False
    #: the registry id this instance was made under (set by ``zmpbench.make``; "" otherwise)
    id: str = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        receives = set(cls.__dict__.get("receives", cls.receives))
        for flag, name in _LEGACY_FLAGS.items():
            value = cls.__dict__.get(flag)
            if isinstance(value, bool):  # a class that still sets needs_support = True
                delattr(cls, flag)  # the property below reads and writes receives
                (receives.add if value else receives.discard)(name)
        cls.receives = _checked_inputs(cls.__qualname__, receives, cls._allowed_inputs)
        if "description" not in cls.__dict__:
            doc = (cls.__dict__.get("__doc__") or "").strip().splitlines()
            cls.description = doc[0] if doc else cls.__name__
        clash = sorted(set(cls.param_names()) & _INTERFACE)
        if clash:
            raise TypeError(
                f"{cls.__qualname__}: parameter {clash[0]!r} would shadow the generator "
                f"interface's {clash[0]!r}; rename the parameter (e.g. preview_samples)"
            )

    def __init__(self) -> None:
        self.model: CartTable | None = None

    # -- configuration -------------------------------------------------------------------
    @classmethod
    def param_names(cls) -> list[str]:
        """The constructor's keyword parameters, in order."""
        sig = inspect.signature(cls.__init__)
        return [
            p.name
            for p in sig.parameters.values()
            if p.name != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        ]

    def get_params(self) -> dict[str, Any]:
        """The constructor parameters, as stored in ``self.<name>`` (scikit-learn convention)."""
        return {name: getattr(self, name) for name in self.param_names()}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    # -- life cycle ------------------------------------------------------------------------
    @abc.abstractmethod
    def preview(self, model: CartTable) -> int | None:
        """Future reference samples needed per tick on ``model``; None: the whole reference.

        Computed from the parameters and the model alone, without ``setup`` (so that
        ``zmpbench list`` can show it without importing a generator's optional packages).
        """

    def import_dependencies(self) -> None:
        """Import the optional packages the generator runs with, before ``setup``.

        The runner calls this before ``setup`` and times it apart (the results column
        ``import_ms``: the first call per process, see :func:`zmpbench.runner.run`), so a
        package's one-time import never counts as set-up. The default imports each module
        of ``requires``; a generator that loads submodules or other packages lazily
        overrides it. A package that is missing or fails to import (a broken shared library)
        raises :class:`~zmpbench.errors.MissingDependency` (a skipped run).
        """
        for name in self.requires:
            import_optional(name, self.install_hint)

    def setup(self, model: CartTable) -> None:
        """Prepare for a model (gains, factorisations). Timed apart from the ticks."""
        self.model = model

    @property
    def extras(self) -> dict[str, Any]:
        """Method-specific facts worth keeping with the run (JSON-serialisable)."""
        return {}


def _flag(name: str) -> property:
    """The legacy boolean ``needs_support``/``needs_plan``: whether ``receives`` holds
    ``name``; setting it adds or removes ``name`` (on the instance)."""

    def get(self: Generator) -> bool:
        return name in self.receives

    def set(self: Generator, value: bool) -> None:
        self.receives = self.receives | {name} if value else self.receives - {name}

    return property(get, set, doc=f"True when ``receives`` holds {name!r} (legacy flag).")


class OnlineGenerator(Generator):
    """A generator driven tick by tick with a bounded preview window.

    ``step(window, **inputs)`` is called with one keyword argument per name in
    ``receives``: ``support=`` the :class:`zmpbench.reference.SupportWindow` of the same
    samples, ``plan=`` the footstep plan known at the tick (or None), ``state=`` the
    measured plant state (3, 2) in the closed loop's feedback mode (None in open loop).
    Where a parameter decides what is used, ``__init__`` sets ``self.receives`` from it
    (``mpc`` with ``constraints=False`` runs on a reference without polygons); the drivers
    ask the instance.
    """

    _allowed_inputs = ONLINE_INPUTS
    needs_support = _flag("support")

    @abc.abstractmethod
    def preview(self, model: CartTable) -> int:
        """Future reference samples needed per tick on ``model`` (no ``setup`` needed)."""

    @abc.abstractmethod
    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        """Start from CoM state x0 (3, 2) with the reference at zmp0 (2,) [m].

        The reference is taken as having been at zmp0 forever before tick 0.
        """

    @abc.abstractmethod
    def step(self, window: np.ndarray, **inputs: Any) -> tuple[np.ndarray, np.ndarray | None]:
        """One control tick.

        window : (preview + 1, 2) reference ZMP at ticks k .. k + preview [m].
        inputs : exactly the names of ``receives`` (see the class docstring). With
            ``state`` not None (feedback mode), state is the measured (3, 2) [c, c', c'']
            per axis, c'' = w^2 (c - p) with p the ZMP the plant applied over the previous
            tick (at tick 0 the reference's initial state): the generator acts on it and
            does not integrate its own model from its previous output.
        Returns the CoM state at tick k, (3, 2) [c, c', c''] per axis (in feedback mode the
        generator's own plan for tick k), and the generator's own desired ZMP at tick k
        (2,) [m] or None if it has none (in feedback mode the ZMP command held over tick k,
        never None).
        """


class OfflineGenerator(Generator):
    """A generator that needs the whole reference at once.

    A generator whose ``receives`` holds ``"plan"`` is called as ``solve(zmp, x0,
    plan=plan)`` with the :class:`zmpbench.plans.FootstepPlan` known at the start (the
    plan ``zmp`` was sampled from), or None where the reference has none (a ZMP CSV): what
    a method that builds a whole-body motion needs besides the ZMP (``kajita-2stage``).
    An offline generator plans once and has no feedback mode.
    """

    _allowed_inputs = OFFLINE_INPUTS
    needs_plan = _flag("plan")

    def preview(self, model: CartTable) -> None:
        """None: an offline generator reads the whole reference."""
        return None

    @abc.abstractmethod
    def solve(
        self, zmp: np.ndarray, x0: np.ndarray, **inputs: Any
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Whole-reference solve: zmp (n, 2) [m], x0 (3, 2); inputs: ``plan=`` where
        ``receives`` holds "plan".

        Returns CoM states (n, 3, 2) and the desired ZMP (n, 2) or None.
        """


_INTERFACE = frozenset(
    name
    for cls in (Generator, OnlineGenerator, OfflineGenerator)
    for name in (*vars(cls), "model", "receives", *_LEGACY_FLAGS)
    if not name.startswith("_")
)


def receives_of(generator: Generator) -> frozenset[str]:
    """What ``generator`` declares it receives, checked (read once per run by the drivers;
    an instance's own declaration is checked here, a class's when it is defined).

    Raises TypeError for a name the generator's kind cannot receive.
    """
    return _checked_inputs(
        type(generator).__qualname__, generator.receives, generator._allowed_inputs
    )


def has_feedback(generator: Generator | type[Generator]) -> bool:
    """Whether a generator (instance or class) implements the closed loop's feedback mode:
    an online generator whose ``receives`` holds "state"."""
    cls = generator if isinstance(generator, type) else type(generator)
    return issubclass(cls, OnlineGenerator) and "state" in generator.receives
