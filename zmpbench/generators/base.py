"""The generator interface and the registry of generators.

A generator turns a reference ZMP into a CoM trajectory of the cart-table model. It is
configured by keyword arguments only (stored unchanged, returned by ``get_params()``),
prepared for a model by ``setup`` and then driven by the runner:

* an :class:`OnlineGenerator` is reset to an initial state and called once per control
  tick with the reference window [k, k + preview_samples] (``preview_samples + 1`` rows);
  the runner cuts the window, so a generator never sees further than it declares;
* an :class:`OfflineGenerator` receives the whole reference once.
"""

from __future__ import annotations

import abc
import difflib
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any, ClassVar, TypeVar

import numpy as np

from zmpbench.errors import ParameterError, UnknownGenerator
from zmpbench.model import CartTable

ENTRY_POINT_GROUP = "zmpbench.generators"


class Generator(abc.ABC):
    """Base class of every walking pattern generator."""

    #: stable registry id, set by :func:`register`
    id: ClassVar[str] = ""
    #: one-line description shown by ``zmpbench list``
    description: ClassVar[str] = ""
    #: True when the generator needs the whole reference at once
    offline: ClassVar[bool] = False

    def __init__(self) -> None:
        self.model: CartTable | None = None

    # -- configuration -------------------------------------------------------------------
    @classmethod
    def param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [
            p.name
            for p in sig.parameters.values()
            if p.name != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        ]

    def get_params(self) -> dict[str, Any]:
        """The constructor parameters, as given (scikit-learn convention)."""
        return {name: getattr(self, name) for name in self.param_names()}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    # -- life cycle ------------------------------------------------------------------------
    def setup(self, model: CartTable) -> None:
        """Prepare for a model (gains, factorisations). Timed apart from the ticks."""
        self.model = model

    @property
    @abc.abstractmethod
    def preview_samples(self) -> int | None:
        """Future reference samples needed per tick; None means the whole reference."""

    @property
    def extras(self) -> dict[str, Any]:
        """Method-specific facts worth keeping with the run (JSON-serialisable)."""
        return {}

    @classmethod
    def unavailable_reason(cls) -> str | None:
        """Why this generator cannot run here (a missing optional package), or None."""
        return None


class OnlineGenerator(Generator):
    """A generator driven tick by tick with a bounded preview window.

    A generator whose class sets ``needs_support = True`` is called as
    ``step(window, support)`` with the :class:`zmpbench.scenarios.SupportWindow` of the
    same samples.
    """

    needs_support: ClassVar[bool] = False

    @property
    @abc.abstractmethod
    def preview_samples(self) -> int:
        """Future reference samples needed per tick (known after ``setup``)."""

    @abc.abstractmethod
    def reset(self, x0: np.ndarray, zmp0: np.ndarray) -> None:
        """Start from CoM state x0 (3, 2) with the reference at zmp0 (2,) [m].

        The reference is taken as having been at zmp0 forever before tick 0.
        """

    @abc.abstractmethod
    def step(self, window: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """One control tick.

        window : (preview_samples + 1, 2) reference ZMP at ticks k .. k + preview [m].
        Returns the CoM state at tick k, (3, 2) [c, c', c''] per axis, and the generator's
        own desired ZMP at tick k (2,) [m] or None if it has none.
        """


class OfflineGenerator(Generator):
    """A generator that needs the whole reference at once."""

    offline = True

    @property
    def preview_samples(self) -> None:
        return None

    @abc.abstractmethod
    def solve(self, zmp: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Whole-reference solve: zmp (n, 2) [m], x0 (3, 2).

        Returns CoM states (n, 3, 2) and the desired ZMP (n, 2) or None.
        """


# ---------------------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------------------

G = TypeVar("G", bound=type[Generator])


@dataclass(frozen=True)
class Unavailable:
    """A generator that could not be loaded, with the reason and the fix."""

    id: str
    reason: str


_REGISTRY: dict[str, type[Generator]] = {}
_UNAVAILABLE: dict[str, Unavailable] = {}
_entry_points_loaded = False


def register(generator_id: str, description: str | None = None) -> Callable[[G], G]:
    """Class decorator: register a generator under a stable id, e.g. "kajita-preview"."""

    def decorator(cls: G) -> G:
        if not (isinstance(cls, type) and issubclass(cls, Generator)):
            raise TypeError(f"@register({generator_id!r}) needs a Generator subclass")
        existing = _REGISTRY.get(generator_id)
        if existing is not None and existing.__qualname__ != cls.__qualname__:
            raise ValueError(f"generator id {generator_id!r} is already taken by {existing}")
        cls.id = generator_id
        doc = (cls.__doc__ or "").strip().splitlines()
        cls.description = description or (doc[0] if doc else generator_id)
        _REGISTRY[generator_id] = cls
        _UNAVAILABLE.pop(generator_id, None)
        return cls

    return decorator


def mark_unavailable(generator_id: str, reason: str) -> None:
    """Record a generator that cannot be used here (missing extra, failed import)."""
    if generator_id not in _REGISTRY:
        _UNAVAILABLE[generator_id] = Unavailable(generator_id, reason)


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plugin must not break the others
            mark_unavailable(ep.name, f"plugin failed to import: {type(exc).__name__}: {exc}")
            continue
        if isinstance(obj, type) and issubclass(obj, Generator) and obj.id == "":
            register(ep.name)(obj)


def registry() -> dict[str, type[Generator]]:
    """Registered generator classes by id (built-ins and entry-point plugins)."""
    import zmpbench.generators  # noqa: F401  (built-ins register on import)

    _load_entry_points()
    return dict(_REGISTRY)


def unavailable() -> dict[str, Unavailable]:
    registry()
    return dict(_UNAVAILABLE)


def get_class(generator_id: str) -> type[Generator]:
    reg = registry()
    if generator_id in reg:
        return reg[generator_id]
    if generator_id in _UNAVAILABLE:
        raise UnknownGenerator(
            f"generator {generator_id!r} is unavailable: {_UNAVAILABLE[generator_id].reason}"
        )
    close = difflib.get_close_matches(generator_id, reg, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise UnknownGenerator(
        f"unknown generator {generator_id!r}{hint}; known generators: {', '.join(sorted(reg))}"
    )


def make(generator_id: str, **params: Any) -> Generator:
    """Build a registered generator by id: ``make("kajita-preview", preview_samples=160)``."""
    cls = get_class(generator_id)
    known = cls.param_names()
    unknown = [p for p in params if p not in known]
    if unknown:
        raise ParameterError(
            f"generator {generator_id!r} has no parameter {unknown[0]!r}; "
            f"its parameters are: {', '.join(known) or '(none)'}"
        )
    return cls(**params)


# ---------------------------------------------------------------------------------------
# Parameter checks shared by the generators
# ---------------------------------------------------------------------------------------


def check_positive(name: str, value: Any, integer: bool = False) -> None:
    """Raise ParameterError unless value is a positive finite number (an int if asked)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if integer and (not float(value).is_integer()):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} must be positive and finite, got {value!r}")


def check_non_negative(name: str, value: Any, below: float | None = None) -> None:
    """Raise ParameterError unless value is a finite number >= 0 (and < ``below``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ParameterError(f"{name} must be finite and >= 0, got {value!r}")
    if below is not None and value >= below:
        raise ParameterError(f"{name} must be below {below:g}, got {value!r}")


def check_flag(name: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise ParameterError(f"{name} must be true or false, got {value!r}")


def ticks_per(name: str, period_s: float, model: CartTable) -> int:
    """How many control ticks make ``period_s``; it must be a whole number of them."""
    ratio = period_s / model.dt_s
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ParameterError(
            f"{name}={period_s} must be a multiple of the control period dt_s={model.dt_s}"
        )
    return int(round(ratio))


def solve_time_extras(solve_s: list[float]) -> dict[str, Any]:
    """Count, median and max [us] of the solves a re-planning generator made."""
    if not solve_s:
        return {}
    us = np.array(solve_s) * 1e6
    return {
        "solves": len(us),
        "solve_us_median": float(np.median(us)),
        "solve_us_max": float(us.max()),
    }


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ParameterError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
