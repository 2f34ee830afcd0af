"""QP back ends for the MPC baseline: one interface over OSQP, CasADi's conic and qpsolvers.

Every back end solves min 1/2 x^T P x + q^T x subject to l <= A x <= u (rows with
l = u are equalities) for a fixed sparsity of P and A, with q, l, u and the values of A
changing between solves, and reports whether it succeeded. OSQP runs with explicit
tolerances (its defaults of 1e-3 are too loose for metres) and warm starts from its
previous solution. Its relative tolerance is 0: OSQP scales eps_rel by the largest of
|P x|, |A^T y| and |q|, and the condensed MPC's gradient reaches 1e5 per metre at
horizons of 3 s (the jerk that holds a ZMP sequence grows like exp(w t)), so eps_rel =
1e-5 let "solved" answers lie decimetres from the minimiser (docs/methods.md#kkt-check).

:func:`kkt_point` checks an answer against the QP's own optimality conditions.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from zmpbench.errors import MissingDependency, ParameterError
from zmpbench.optional import install_hint
from zmpbench.qp_check import KktPoint, active_rows, kkt_point  # noqa: F401 (read here)

INF = 1e20
#: solver names qpsolvers knows, installed or not, and what installs each (qpsolvers
#: finds a solver by importing its package)
QPSOLVERS_INSTALL = {
    "clarabel": "pip install clarabel",
    "copt": "pip install coptpy (and a COPT licence)",
    "cvxopt": "pip install cvxopt",
    "daqp": "pip install daqp",
    "ecos": "pip install ecos",
    "gurobi": "pip install gurobipy (and a Gurobi licence beyond small problems)",
    "highs": "pip install highspy",
    "hpipm": "HPIPM's Python interface, hpipm_python, built from its source",
    "jaxopt_osqp": "pip install jaxopt",
    "kvxopt": "pip install kvxopt",
    "mosek": "pip install mosek (and a MOSEK licence)",
    "osqp": "pip install osqp",
    "piqp": "pip install piqp",
    "proxqp": "pip install proxsuite",
    "pyqpmad": "pip install pyqpmad",
    "qpalm": "pip install qpalm",
    "qpax": "pip install qpax",
    "qpoases": "qpOASES's Python interface, built from its source",
    "qpswift": "qpSWIFT's Python interface, built from its source",
    "qtqp": "pip install qtqp",
    "quadprog": "pip install quadprog",
    "scs": "pip install scs",
    "sip": "pip install sip-qp-python",
}
KNOWN_QPSOLVERS = tuple(QPSOLVERS_INSTALL)
#: the qpsolvers solvers the ``solvers`` extra of zmpbench installs (pyproject.toml)
SOLVERS_EXTRA = ("clarabel", "daqp", "highs", "proxqp", "quadprog")
#: how to install that extra from a checkout of zmpbench
SOLVERS_EXTRA_INSTALL = install_hint("solvers")


def missing_solver_message(solver: str, available: list[str]) -> str:
    """Why a known qpsolvers solver cannot be used here, and what installs it."""
    extra = ", ".join(SOLVERS_EXTRA)
    if solver in SOLVERS_EXTRA:
        how = f"{SOLVERS_EXTRA_INSTALL} (it brings {extra}), or {QPSOLVERS_INSTALL[solver]}"
    else:
        how = f"{QPSOLVERS_INSTALL[solver]}; the solvers extra does not bring it, only {extra}"
    return (
        f"QP solver {solver!r} is a qpsolvers back end that is not installed here: {how}; "
        f"usable here: {', '.join(available)}"
    )


#: CasADi conic plugins, named "casadi-PLUGIN" (whether this CasADi build has one is
#: checked at set-up: one it lacks is a skipped run)
CASADI_CONIC_PLUGINS = (
    "cbc",
    "clp",
    "cplex",
    "daqp",
    "fatrop",
    "gurobi",
    "highs",
    "hpipm",
    "ipqp",
    "nlpsol",
    "ooqp",
    "osqp",
    "proxqp",
    "qpoases",
    "qrqp",
    "sqic",
    "superscs",
)


def check_solver(name: str, value: object) -> None:
    """Raise ParameterError naming the parameter ``name`` unless ``value`` names a QP back
    end :func:`make_backend` knows, installed or not ('osqp', 'casadi-PLUGIN', a qpsolvers
    solver, or 'qpsolvers-SOLVER'); one that is not installed is skipped at set-up."""
    if (
        isinstance(value, str)
        and (
            value.removeprefix("qpsolvers-") in KNOWN_QPSOLVERS  # "osqp" among them
            or (value.startswith("casadi-") and value[len("casadi-") :] in CASADI_CONIC_PLUGINS)
        )
    ):
        return
    raise ParameterError(
        f"{name} must be 'osqp' (direct), 'casadi-PLUGIN' with PLUGIN one of "
        f"{', '.join(CASADI_CONIC_PLUGINS)}, or a qpsolvers solver (optionally "
        f"'qpsolvers-SOLVER'), one of {', '.join(KNOWN_QPSOLVERS)}; got {value!r}"
    )


@dataclass
class QpResult:
    """A back end's answer: x where it reports success (ok), its status and iterations;
    ``iterate``: its last iterate where it has one, also when it did not converge (an
    iterate is only a guess of the active set, never an answer: zmpbench.qp_check)."""

    x: np.ndarray | None
    ok: bool
    status: str
    iterations: int = -1
    iterate: np.ndarray | None = None


class QpBackend(abc.ABC):
    """A QP solver set up once for a sparsity pattern, then solved repeatedly."""

    name: str = ""

    def __init__(self, P: sp.csc_matrix, A: sp.csc_matrix, eps: float, max_iter: int) -> None:
        self.P = sp.csc_matrix(P)
        self.A = sp.csc_matrix(A)
        self.eps = eps
        self.max_iter = max_iter

    @abc.abstractmethod
    def solve(
        self,
        q: np.ndarray,
        lower: np.ndarray | None,
        upper: np.ndarray | None,
        Ax: np.ndarray | None,
    ) -> QpResult:
        """Solve with a new q and, when given, new bounds and values of A (same pattern).

        lower None means every row is one-sided (-inf <= A x <= upper); upper is None only
        when A has no rows.
        """


class OsqpBackend(QpBackend):
    """OSQP through its own Python interface, warm-started."""

    name = "osqp"

    def __init__(self, P, A, eps, max_iter, **settings: Any) -> None:
        super().__init__(P, A, eps, max_iter)
        import osqp

        self._osqp = osqp
        self.solver = osqp.OSQP()
        self.solver.setup(
            P=sp.triu(self.P, format="csc"),
            q=np.zeros(self.P.shape[0]),
            A=self.A,
            l=np.full(self.A.shape[0], -np.inf),
            u=np.full(self.A.shape[0], np.inf),
            eps_abs=settings.pop("eps_abs", eps),
            eps_rel=settings.pop("eps_rel", 0.0),  # see the module docstring
            max_iter=max_iter,
            warm_starting=True,
            polishing=settings.pop("polishing", False),
            verbose=False,
            **settings,
        )
        self._solved = osqp.SolverStatus.OSQP_SOLVED
        # osqp 1.x's OSQP.solve() builds an info namespace on every call (~15 us here);
        # the extension object it wraps solves the same problem without that overhead.
        ext = getattr(self.solver, "_solver", None)
        needed = ("update_data_vec", "update_data_mat", "solve", "info", "solution")
        self._ext = ext if ext is not None and all(hasattr(ext, a) for a in needed) else None
        self._infinity = float(self.solver.constant("OSQP_INFTY"))

    def solve(self, q, lower, upper, Ax) -> QpResult:
        ext = self._ext
        if ext is None:  # the public interface, slower per call
            given = (("q", q), ("l", lower), ("u", upper), ("Ax", Ax))
            self.solver.update(**{k: v for k, v in given if v is not None})
            res = self.solver.solve(raise_error=False)
            ok = res.info.status_val == self._solved
            x = None if res.x is None else np.array(res.x, dtype=float)
            return QpResult(x if ok else None, ok, res.info.status, int(res.info.iter), x)
        # the extension takes OSQP's own infinity, as OSQP.update does; with lower None
        # the lower bounds set up (-inf) stay
        if lower is not None:
            lower = np.maximum(lower, -self._infinity)
        if upper is not None:
            upper = np.minimum(upper, self._infinity)
        ext.update_data_vec(q=q, l=lower, u=upper)
        if Ax is not None:
            ext.update_data_mat(P_x=None, P_i=None, A_x=Ax, A_i=None)
        ext.solve()
        info = ext.info
        ok = info.status_val == self._solved
        x = np.array(ext.solution.x, dtype=float)
        return QpResult(x if ok else None, ok, info.status, int(info.iter), x)


class CasadiConicBackend(QpBackend):
    """A solver through CasADi's conic interface (``casadi.conic``), e.g. its osqp plugin."""

    def __init__(self, P, A, eps, max_iter, plugin: str = "osqp") -> None:
        super().__init__(P, A, eps, max_iter)
        import casadi as ca

        self.name = f"casadi-{plugin}"
        self._ca = ca
        h_sp = ca.Sparsity(self.P.shape[0], self.P.shape[1], self.P.indptr, self.P.indices)
        a_sp = ca.Sparsity(self.A.shape[0], self.A.shape[1], self.A.indptr, self.A.indices)
        opts: dict[str, Any] = {"error_on_fail": False}
        if plugin == "osqp":
            opts["osqp"] = {
                "eps_abs": eps,
                "eps_rel": 0.0,  # see the module docstring
                "max_iter": max_iter,
                "verbose": False,
                "polishing": False,
            }
            opts["warm_start_primal"] = True
        self.solver = ca.conic("mpc_qp", plugin, {"h": h_sp, "a": a_sp}, opts)
        self._h = ca.DM(h_sp, self.P.data)
        self._a_sp = a_sp
        self._a_data = self.A.data.copy()
        self._x0 = np.zeros(self.P.shape[0])

    def solve(self, q, lower, upper, Ax) -> QpResult:
        ca = self._ca
        if Ax is not None:
            self._a_data = np.asarray(Ax, dtype=float)
        m = self.A.shape[0]
        lba = np.full(m, -INF) if lower is None else np.maximum(lower, -INF)
        uba = np.full(m, INF) if upper is None else np.minimum(upper, INF)
        out = self.solver(
            h=self._h, g=q, a=ca.DM(self._a_sp, self._a_data), lba=lba, uba=uba, x0=self._x0
        )
        stats = self.solver.stats()
        ok = bool(stats.get("success", False))
        x = np.asarray(out["x"]).ravel()
        if ok:
            self._x0 = x
        return QpResult(
            x if ok else None,
            ok,
            str(stats.get("return_status", "")),
            int(stats.get("iter_count", -1)) if "iter_count" in stats else -1,
        )


class QpsolversBackend(QpBackend):
    """Any solver that qpsolvers finds installed (``qpsolvers.available_solvers``)."""

    #: solvers that want dense matrices
    DENSE = {"quadprog", "daqp", "qpoases", "proxqp", "piqp", "hpipm", "qpalm_dense"}

    def __init__(self, P, A, eps, max_iter, solver: str = "osqp") -> None:
        super().__init__(P, A, eps, max_iter)
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            known = ", ".join(available_solvers())
            if solver in KNOWN_QPSOLVERS:
                raise MissingDependency(missing_solver_message(solver, available_solvers()))
            raise ParameterError(f"unknown QP solver {solver!r}; usable here: {known}")
        self.name = solver
        self._qpsolvers = qpsolvers
        self._dense = solver in self.DENSE
        self._P = self.P.toarray() if self._dense else self.P
        self._split: tuple | None = None
        self._x0: np.ndarray | None = None
        self._options = solver_options(solver, eps, max_iter)

    def solve(self, q, lower, upper, Ax) -> QpResult:
        if Ax is not None:
            self.A = sp.csc_matrix((Ax, self.A.indices, self.A.indptr), shape=self.A.shape)
            self._split = None
        G = h = A_eq = b_eq = None
        if upper is not None and self.A.shape[0]:
            if lower is None:
                lower = np.full(self.A.shape[0], -np.inf)
            eq = np.isfinite(lower) & (lower == upper)
            above, below = np.isfinite(upper) & ~eq, np.isfinite(lower) & ~eq
            G, A_eq = self._split_matrices(eq, above, below)
            h = np.concatenate([upper[above], -lower[below]])
            b_eq = upper[eq] if A_eq is not None else None
            if G is not None and G.shape[0] == 0:
                G = h = None
        problem = self._qpsolvers.Problem(self._P, q, G, h, A_eq, b_eq)
        try:
            sol = self._qpsolvers.solve_problem(
                problem, solver=self.name, initvals=self._x0, **self._options
            )
        except Exception as exc:  # a back end's own error is a failed tick, not a crash
            return QpResult(None, False, f"{type(exc).__name__}: {exc}")
        ok = bool(sol.found) and sol.x is not None and np.all(np.isfinite(sol.x))
        if ok:
            self._x0 = sol.x
        return QpResult(sol.x if ok else None, ok, "solved" if ok else "not found")

    def _split_matrices(self, eq, above, below):
        """(G, A_eq) for rows l = u (equalities), finite u and finite l; kept between ticks
        while A's values and the pattern of finite bounds stay the same."""
        key = (eq.tobytes(), above.tobytes(), below.tobytes())
        if self._split is None or self._split[0] != key:
            A = sp.csr_matrix(self.A)
            G = sp.vstack([A[above], -A[below]], format="csc")
            A_eq = sp.csc_matrix(A[eq]) if eq.any() else None
            if self._dense:
                G = G.toarray()
                A_eq = A_eq.toarray() if A_eq is not None else None
            self._split = (key, G, A_eq)
        return self._split[1], self._split[2]


def solver_options(solver: str, eps: float, max_iter: int) -> dict[str, Any]:
    """Tolerances for each qpsolvers back end, set explicitly rather than left at defaults."""
    return {
        "osqp": {"eps_abs": eps, "eps_rel": 0.0, "max_iter": max_iter, "polishing": False},
        "proxqp": {"eps_abs": eps, "eps_rel": 0.0, "max_iter": max_iter},
        "clarabel": {"tol_feas": eps, "tol_gap_abs": eps, "tol_gap_rel": eps, "max_iter": max_iter},
        "highs": {
            "primal_feasibility_tolerance": eps,
            "dual_feasibility_tolerance": eps,
            "output_flag": False,
        },
        "daqp": {"primal_tol": eps},
        "piqp": {"eps_abs": eps, "eps_rel": eps, "max_iter": max_iter},
        "scs": {"eps_abs": eps, "eps_rel": eps, "max_iters": max_iter},
    }.get(solver, {})


def available_solvers() -> list[str]:
    """Every ``solver`` value the MPC accepts on this machine."""
    import casadi as ca
    import qpsolvers

    names = ["osqp"]
    if ca.has_conic("osqp"):
        names.append("casadi-osqp")
    names += [f"qpsolvers-{s}" if s == "osqp" else s for s in sorted(qpsolvers.available_solvers)]
    return names


def backend_package(solver: str) -> str:
    """The top-level package back end ``solver`` imports (a core dependency)."""
    if solver == "osqp":
        return "osqp"
    return "casadi" if solver.startswith("casadi-") else "qpsolvers"


def import_backend(solver: str) -> None:
    """Import the packages of back end ``solver`` (its one-time import is no set-up);
    MissingDependency where it is not installed here, as :func:`make_backend` would
    raise it."""
    if solver == "osqp":
        import osqp  # noqa: F401
    elif solver.startswith("casadi-"):
        import casadi as ca

        if not ca.has_conic(solver.removeprefix("casadi-")):
            raise MissingDependency(
                f"this CasADi build has no conic plugin {solver.removeprefix('casadi-')!r} "
                f"(or cannot load the solver it wraps); usable here: "
                f"{', '.join(available_solvers())}"
            )
    else:
        import qpsolvers

        if solver.removeprefix("qpsolvers-") not in qpsolvers.available_solvers:
            raise MissingDependency(missing_solver_message(solver, available_solvers()))


def make_backend(
    solver: str, P, A, eps: float, max_iter: int, osqp_settings: dict | None = None
) -> QpBackend:
    """Build a back end by name: 'osqp', 'casadi-<plugin>', or a qpsolvers solver name.

    osqp_settings : extra OSQP settings for the direct 'osqp' back end (e.g. rho).
    """
    if solver == "osqp":
        return OsqpBackend(P, A, eps, max_iter, **(osqp_settings or {}))
    if solver.startswith("casadi-"):
        import_backend(solver)  # a known plugin (check_solver) this build may lack
        return CasadiConicBackend(P, A, eps, max_iter, solver.removeprefix("casadi-"))
    return QpsolversBackend(P, A, eps, max_iter, solver.removeprefix("qpsolvers-"))
