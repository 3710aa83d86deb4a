"""The two Ipopt backends of the refinement: CasADi's wheel, and Debian's Ipopt through cyipopt.

Both solve the same :class:`formulations.refine_model.ConvexModel` with the same
options (:func:`ipopt_options`); the CasADi one derives its derivatives
automatically, the cyipopt one uses hand-coded ones (``_HandCodedRows``), so
their agreement also checks the derivatives.
"""

from __future__ import annotations

import ctypes
import functools
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from formulations.refine_model import ConvexModel
from seamless.errors import InputError

__all__ = ["BACKENDS", "ipopt_options", "solver_version", "solve_casadi", "solve_cyipopt", "SUCCESS"]

BACKENDS = ("casadi", "cyipopt")

# -- solver settings -------------------------------------------------------------
def ipopt_options(tol: float, max_iter: int) -> dict[str, Any]:
    """The Ipopt options both backends use.

    ``tol`` bounds Ipopt's scaled overall error and, absolutely, the primal
    and dual infeasibility and the complementarity (``constr_viol_tol``,
    ``dual_inf_tol``, ``compl_inf_tol``), in the model's scaled units. The
    options whose defaults differ between Ipopt versions (``honor_original_bounds``
    is ``yes`` in 3.11 and ``no`` in 3.14), or that matter for agreement, are
    set explicitly.
    """
    return {
        "tol": tol,
        "constr_viol_tol": tol,
        "dual_inf_tol": tol,
        "compl_inf_tol": tol,
        "acceptable_tol": max(tol, 1e-7),
        "max_iter": int(max_iter),
        "mu_strategy": "monotone",
        "nlp_scaling_method": "gradient-based",
        "fixed_variable_treatment": "make_parameter",
        "bound_relax_factor": 0.0,  # keep f_s > 0 strictly: the speed rows' domain
        "honor_original_bounds": "yes",  # the default of Ipopt 3.11, not of 3.14
        "hessian_approximation": "exact",
        "linear_solver": "mumps",
        "print_level": 0,
        "sb": "yes",
    }


_STATUS = {
    0: "Solve_Succeeded",
    1: "Solved_To_Acceptable_Level",
    2: "Infeasible_Problem_Detected",
    3: "Search_Direction_Becomes_Too_Small",
    4: "Diverging_Iterates",
    5: "User_Requested_Stop",
    6: "Feasible_Point_Found",
    -1: "Maximum_Iterations_Exceeded",
    -2: "Restoration_Failed",
    -3: "Error_In_Step_Computation",
    -4: "Maximum_CpuTime_Exceeded",
    -10: "Not_Enough_Degrees_Of_Freedom",
    -11: "Invalid_Problem_Definition",
    -12: "Invalid_Option",
    -13: "Invalid_Number_Detected",
    -100: "Unrecoverable_Exception",
    -101: "NonIpopt_Exception_Thrown",
    -102: "Insufficient_Memory",
    -199: "Internal_Error",
}
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class _Solution:
    x: np.ndarray
    status: str
    iterations: int


@functools.cache
def solver_version(backend: str) -> str:
    """The backend's and its Ipopt's versions, e.g. ``"casadi 3.8.2, Ipopt 3.14.19"``."""
    if backend == "casadi":
        import casadi

        ipopt = "unknown"
        try:  # Ipopt >= 3.14 exports GetIpoptVersion; the wheel ships its libipopt
            lib = ctypes.CDLL(os.path.join(os.path.dirname(casadi.__file__), "libipopt.so"))
            v = [ctypes.c_int() for _ in range(3)]
            lib.GetIpoptVersion(*(ctypes.byref(c) for c in v))
            ipopt = ".".join(str(c.value) for c in v)
        except (OSError, AttributeError):
            pass
        return f"casadi {casadi.__version__}, Ipopt {ipopt}"
    if backend == "cyipopt":
        import cyipopt

        ipopt = ".".join(str(c) for c in getattr(cyipopt, "IPOPT_VERSION", ())) or "unknown"
        return f"cyipopt {cyipopt.__version__}, Ipopt {ipopt}"
    raise InputError("backend", backend, f"unknown backend; known: {', '.join(BACKENDS)}")


# -- backend 1: CasADi + Ipopt ---------------------------------------------------
def solve_casadi(model: ConvexModel, options: dict[str, Any]) -> _Solution:
    import casadi as ca

    P = model.num_points
    x = ca.SX.sym("x", model.num_vars)
    zero = ca.SX.zeros(2, 1)

    def z(p: int) -> ca.SX:
        return zero if p < 0 else x[2 * p : 2 * p + 2]

    rows = []
    sp = model.speed
    for a, b, f in zip(sp.a, sp.b, sp.f):
        fs = x[2 * P + int(f)]
        rows.append((ca.sumsqr(z(int(a)) - z(int(b))) + sp.eps**2) / fs - fs)
    for a, b in zip(model.ranges.a, model.ranges.b):
        rows.append(ca.sumsqr(z(int(a)) - z(int(b))))
    for a, b, u in zip(model.linear.a, model.linear.b, model.linear.u):
        rows.append(ca.dot(ca.DM(u), z(int(a)) - z(int(b))))
    g = ca.vertcat(*rows) if rows else ca.SX.zeros(0, 1)
    solver = ca.nlpsol(
        "refine", "ipopt", {"x": x, "f": ca.sum1(x[2 * P :]), "g": g},
        {"print_time": False, "error_on_fail": False, **{f"ipopt.{k}": v for k, v in options.items()}},
    )
    cl, cu = model.row_bounds()
    out = solver(x0=model.x0, lbx=model.lb, ubx=model.ub, lbg=cl, ubg=cu)
    stats = solver.stats()
    return _Solution(
        x=np.array(out["x"], dtype=float).reshape(-1),
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
    )


# -- backend 2: cyipopt on the system's Ipopt, hand-coded derivatives --------------
class _HandCodedRows:
    """The rows with exact, hand-derived first and second derivatives (the cyipopt interface).

    With ``d = z_a - z_b``, ``r2 = ||d||^2 + eps^2``:

    * speed ``g = r2 / f - f`` (``f > 0``): ``dg/dz_a = 2 d / f = -dg/dz_b``,
      ``dg/df = -r2 / f^2 - 1``; Hessian ``(2 / f) [[I, -I], [-I, I]]`` in
      ``(z_a, z_b)``, ``-+ 2 d / f^2`` between ``z_a`` (``z_b``) and ``f``,
      ``2 r2 / f^3`` in ``(f, f)``;
    * range ``g = ||d||^2``: ``dg/dz_a = 2 d = -dg/dz_b``; Hessian
      ``2 [[I, -I], [-I, I]]`` (only the blocks of ends that are not the BS,
      which is the origin);
    * linear ``g = u . d``: ``dg/dz_a = u = -dg/dz_b``; no Hessian.

    The objective ``sum f`` is linear, so the Lagrangian Hessian is
    ``sum_c lambda_c Hess g_c``; its lower triangle is assembled over a fixed
    pattern of unique entries (duplicates summed here, not left to Ipopt).
    """

    def __init__(self, model: ConvexModel) -> None:
        n, P = model.num_vars, model.num_points
        self.n, self.P = n, P
        self.sp, self.rg, self.ln = model.speed, model.ranges, model.linear
        ns, nr, nl = len(self.sp), len(self.rg), len(self.ln)
        self.m = ns + nr + nl
        self.iterations = 0
        self.grad_f = np.zeros(n)
        self.grad_f[2 * P :] = 1.0

        jr, jc = [], []  # Jacobian pattern in the order jacobian() fills it
        for c, (a, b, f) in enumerate(zip(self.sp.a, self.sp.b, self.sp.f)):
            jr += [c] * 5
            jc += [2 * a, 2 * a + 1, 2 * b, 2 * b + 1, 2 * P + f]
        for c, (a, b) in enumerate(zip(self.rg.a, self.rg.b)):
            for p in (a, b):
                if p >= 0:
                    jr += [ns + c] * 2
                    jc += [2 * p, 2 * p + 1]
        for c, (a, b) in enumerate(zip(self.ln.a, self.ln.b)):
            for p in (a, b):
                if p >= 0:
                    jr += [ns + nr + c] * 2
                    jc += [2 * p, 2 * p + 1]
        self.jac_rows, self.jac_cols = np.array(jr, dtype=int), np.array(jc, dtype=int)

        # Hessian contributions: key i * n + j (i >= j), row, kind, sign, coordinate
        #   kind 0: range, value 2 sign; 1: speed z-z, 2 sign / f; 2: speed z-f, -2 sign d_t / f^2;
        #   3: speed f-f, 2 r2 / f^3
        keys, rows, kind, sign, coord = [], [], [], [], []

        def add(key: int, row: int, k: int, sg: float = 1.0, t: int = 0) -> None:
            keys.append(key), rows.append(row), kind.append(k), sign.append(sg), coord.append(t)

        for c, (a, b, f) in enumerate(zip(self.sp.a, self.sp.b, self.sp.f)):
            ends = ((a, 1.0), (b, -1.0))
            fk = 2 * P + f
            for t in (0, 1):
                for pi, si in ends:
                    for pj, sj in ends:
                        gi, gj = 2 * pi + t, 2 * pj + t
                        if gi >= gj:
                            add(gi * n + gj, c, 1, si * sj)
                for pi, si in ends:
                    add(fk * n + 2 * pi + t, c, 2, si, t)  # f comes after every position
            add(fk * n + fk, c, 3)
        for c, (a, b) in enumerate(zip(self.rg.a, self.rg.b)):
            ends = [(p, sg) for p, sg in ((a, 1.0), (b, -1.0)) if p >= 0]
            for t in (0, 1):
                for pi, si in ends:
                    for pj, sj in ends:
                        gi, gj = 2 * pi + t, 2 * pj + t
                        if gi >= gj:
                            add(gi * n + gj, ns + c, 0, si * sj)
        self.hess_keys, slot = np.unique(np.array(keys, dtype=int), return_inverse=True)
        self._slot = slot.reshape(-1)
        self._h_row = np.array(rows, dtype=int)
        self._h_kind = np.array(kind, dtype=int)
        self._h_sign = np.array(sign, dtype=float)
        self._h_coord = np.array(coord, dtype=int)
        self._h_sprow = np.where(self._h_kind > 0, self._h_row, 0)  # speed row index (0 where unused)

    def _d(self, x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # point -1 (the BS, the origin) reads a zero row appended after the P points
        z = np.vstack([np.asarray(x[: 2 * self.P], dtype=float).reshape(-1, 2), np.zeros((1, 2))])
        return z[np.where(a < 0, self.P, a)] - z[np.where(b < 0, self.P, b)]

    def _speed_terms(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self._d(x, self.sp.a, self.sp.b)
        f = np.asarray(x, dtype=float)[2 * self.P + self.sp.f]
        return d, f, (d**2).sum(axis=1) + self.sp.eps**2

    # -- the cyipopt problem interface
    def objective(self, x: np.ndarray) -> float:
        return float(self.grad_f @ x)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return self.grad_f

    def constraints(self, x: np.ndarray) -> np.ndarray:
        d, f, r2 = self._speed_terms(x)
        dr = self._d(x, self.rg.a, self.rg.b)
        dl = self._d(x, self.ln.a, self.ln.b)
        return np.concatenate([r2 / f - f, (dr**2).sum(axis=1), (self.ln.u * dl).sum(axis=1)])

    def jacobianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.jac_rows, self.jac_cols

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        d, f, r2 = self._speed_terms(x)
        w = 2 * d / f[:, None]
        out = [np.column_stack([w, -w, -r2 / f**2 - 1.0]).reshape(-1)]
        dr = self._d(x, self.rg.a, self.rg.b)
        out += [2 * sg * di for di, a, b in zip(dr, self.rg.a, self.rg.b) for p, sg in ((a, 1), (b, -1)) if p >= 0]
        out += [sg * u for u, a, b in zip(self.ln.u, self.ln.a, self.ln.b) for p, sg in ((a, 1), (b, -1)) if p >= 0]
        return np.concatenate([np.asarray(v, dtype=float).reshape(-1) for v in out])

    def hessianstructure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.hess_keys // self.n, self.hess_keys % self.n

    def hessian(self, x: np.ndarray, lagrange: np.ndarray, obj_factor: float) -> np.ndarray:
        lam = np.asarray(lagrange, dtype=float)[self._h_row]
        coef = 2.0 * self._h_sign
        if len(self.sp):
            d, f, r2 = self._speed_terms(x)
            r, k = self._h_sprow, self._h_kind
            fr = f[r]
            coef = np.select(
                [k == 1, k == 2, k == 3],
                [2.0 * self._h_sign / fr, -2.0 * self._h_sign * d[r, self._h_coord] / fr**2, 2.0 * r2[r] / fr**3],
                default=coef,
            )
        return np.bincount(self._slot, weights=lam * coef, minlength=len(self.hess_keys))

    def intermediate(self, alg_mod, iter_count, *args) -> bool:  # noqa: ANN001
        self.iterations = int(iter_count)
        return True


def solve_cyipopt(model: ConvexModel, options: dict[str, Any]) -> _Solution:
    import cyipopt

    rows = _HandCodedRows(model)
    cl, cu = model.row_bounds()
    problem = cyipopt.Problem(
        n=model.num_vars, m=rows.m, problem_obj=rows, lb=model.lb, ub=model.ub, cl=cl, cu=cu
    )
    for key, value in options.items():
        problem.add_option(key, value)
    x, info = problem.solve(model.x0.copy())
    return _Solution(
        x=np.asarray(x, dtype=float),
        status=_STATUS.get(int(info["status"]), f"status {info['status']}"),
        iterations=rows.iterations,
    )
