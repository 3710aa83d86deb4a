"""Solving the stage model of P2 as a convex MINLP with Bonmin: the ``minlp`` method.

The model, its constraint families and why it is convex are in
:mod:`formulations.minlp_model`.

Certificates
------------
Bonmin's ``B-BB`` is a branch and bound whose node bounds are these NLP
relaxations solved by Ipopt; for a convex MINLP it is an exact algorithm, up
to the tolerances listed in :func:`bonmin_options`. When it ends with
``SUCCESS`` and its log shows no failed node NLP, the optimum is proven, and
``lower_bound = objective - slack`` (:func:`proven_lower_bound`); the model
relaxes the exact one (``eps``, ``SLAB``), so this bounds the exact stage
model. Bonmin through CasADi reports no dual bound otherwise (time limit,
failures: ``lower_bound = None``; the best bound Cbc prints is recorded in the
notes only). The upper bound is always a verified plan, its completion time
recomputed exactly.

``d_safe`` (eq. 14) is not modelled (nonconvex), like the MILP's default; the
plan read back goes through :class:`formulations.solve.BestPlan`, which
repairs a separation breach or does not count the plan. ``polygon`` and
``threads`` are accepted for a common signature and ignored (the norms are
exact; B-BB runs on one thread).

"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import os
import pickle
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from formulations.minlp_model import EPS_M, MinlpModel, build_minlp, initial_point, stage_plan_from_solution
from formulations.options import StageOptions
from formulations.results import (BestPlan, Candidate, MilpRun, SolveResult, close_sandwich, heuristic_candidates,
                                  outcome_of, refined)
from seamless.instance import Instance
from seamless.method import Method, Outcome, Progress, option, register
from seamless.plan import StagePlan

__all__ = ["ABS_GAP_S", "NLP_SLACK_S", "MinlpOptions", "Minlp", "bonmin_options", "proven_lower_bound",
           "solve_minlp"]


ABS_GAP_S = 1e-5
"""Bonmin's absolute gap (``allowable_gap``) and cutoff decrement (``cutoff_decr``), in seconds."""

NLP_SLACK_S = 1e-5
"""Allowance for Ipopt's tolerance in a node bound, in seconds (added to the proven lower bound's slack)."""

OPTIMAL_ABS_S = 10 * ABS_GAP_S
"""Besides ``formulations.results.OPTIMAL_GAP`` (relative), the absolute gap within which a proven result is
called ``optimal``: the model's relaxations (``EPS_M``, ``SLAB``) and tolerances leave its bound a few 1e-6 s
below the exact optimum."""

IPOPT_TOL = 1e-8
"""Ipopt's tolerance inside Bonmin, in the scaled units."""

IPOPT_MAX_ITER = 1000
"""Ipopt's iteration limit per node NLP (a node that needs more is a failure, which voids the proof)."""



# -- Bonmin ----------------------------------------------------------------------------
def bonmin_options(mm: MinlpModel, *, time_limit: float | None, gap: float | None,
                   cutoff: float | None, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The Bonmin (and inner Ipopt) options, as CasADi ``nlpsol`` options.

    - ``algorithm = B-BB``: NLP-based branch and bound, exact for a convex MINLP.
    - ``node_comparison = best-bound``: the open node with the smallest bound
      first, so that a time limit leaves the best bound possible.
    - ``allowable_gap`` (absolute) and ``cutoff_decr``: :data:`ABS_GAP_S`
      seconds; ``allowable_fraction_gap`` = ``gap`` (0 by default). These
      (with the NLP slack) are what "optimal" means.
    - ``nlp_failure_behavior = fathom``: a node whose NLP Ipopt cannot solve
      is dropped instead of ending the whole search (with ``stop``, Bonmin
      throws and the incumbent is lost). Every such failure appears in the
      log, and :func:`solve_minlp` then does not trust the proof.
    - ``num_retry_unsolved_random_point = 2``: a failed NLP is first retried
      from two random points.
    - ``time_limit``: the whole search (Bonmin measures CPU seconds).
    - ``cutoff``: from a warm start's completion time, if any.
    - Ipopt: ``tol = constr_viol_tol =`` :data:`IPOPT_TOL` (scaled units),
      ``bound_relax_factor = 1e-10``, ``max_iter`` :data:`IPOPT_MAX_ITER`;
      Bonmin's own Ipopt defaults for MINLP (``mu_oracle probing``,
      ``expect_infeasible_problem yes``, ``required_infeasibility_reduction
      0.1``, ``gamma_theta 1e-4``) are set back to Ipopt's (``quality-function``,
      ``no``, ``0.9``, ``1e-5``): on these NLPs they made Ipopt report
      feasible nodes infeasible several times as often. Output off
      (``print_level 0``, ``sb yes``); Bonmin's own log (one line per node
      NLP, ``nlp_log_level 1``) is captured and read.
    - ``extra``: any further options (Bonmin's or Ipopt's names), last.
    """
    u = mm.time_unit
    o: dict[str, Any] = {
        "algorithm": "B-BB",
        "node_comparison": "best-bound",
        "allowable_gap": ABS_GAP_S / u,
        "allowable_fraction_gap": 0.0 if gap is None else float(gap),
        "cutoff_decr": ABS_GAP_S / u,
        "nlp_failure_behavior": "fathom",
        "num_retry_unsolved_random_point": 2,
        "tol": IPOPT_TOL,
        "constr_viol_tol": IPOPT_TOL,
        "bound_relax_factor": 1e-10,
        "mu_strategy": "adaptive",
        "mu_oracle": "quality-function",
        "expect_infeasible_problem": "no",
        "required_infeasibility_reduction": 0.9,
        "gamma_theta": 1e-5,
        "max_iter": IPOPT_MAX_ITER,
        "print_level": 0,
        "sb": "yes",
        "bb_log_level": 1,
        "nlp_log_level": 1,  # one line per node NLP: how failures are detected (_nlp_failures)
    }
    if time_limit is not None:
        o["time_limit"] = float(time_limit)
    if cutoff is not None:
        o["cutoff"] = float(cutoff) / u
    o.update(extra or {})
    return {f"bonmin.{k}": v for k, v in o.items()}


def proven_lower_bound(objective_s: float, gap: float | None) -> float:
    """The lower bound a proven-optimal B-BB certifies, in seconds.

    ``objective - (ABS_GAP_S + ABS_GAP_S + NLP_SLACK_S) - gap |objective|``:
    Bonmin stops when the best open bound is within ``allowable_gap`` or
    ``allowable_fraction_gap`` of the incumbent, a node whose bound is within
    ``cutoff_decr`` of it is pruned, and every node bound is an Ipopt optimum
    accurate to about ``NLP_SLACK_S``. The model relaxes the exact flights
    (module docstring), so the bound holds for the exact stage model.
    """
    rel = 0.0 if gap is None else float(gap)
    return objective_s - 2 * ABS_GAP_S - NLP_SLACK_S - rel * abs(objective_s)


_NODES = re.compile(r"took\s+(\d+)\s+iterations\s+and\s+(\d+)\s+nodes")
_BEST_POSSIBLE = re.compile(r"best possible\s+([-+0-9.eE]+)")
_NUMBER = re.compile(r"^r?\d+$")

# The child process that runs Bonmin: it needs only CasADi (a crash of the
# native solver, e.g. a segmentation fault, then ends the child, not the caller).
_CHILD = r"""
import pickle, sys
import casadi as ca
with open(sys.argv[1], "rb") as fh:
    job = pickle.load(fh)
F = ca.Function.deserialize(job["nlp"])
x = ca.SX.sym("x", job["n"])
f, g = F(x)
solver = ca.nlpsol("p2_minlp", "bonmin", {"x": x, "f": f, "g": g}, job["opts"])
out = solver(x0=job["x0"], lbx=job["lbx"], ubx=job["ubx"], lbg=job["lbg"], ubg=job["ubg"])
stats = solver.stats()
sys.stdout.flush()
with open(sys.argv[2], "wb") as fh:
    pickle.dump({"x": [float(v) for v in ca.DM(out["x"]).full().ravel()], "f": float(out["f"]),
                 "status": str(stats.get("return_status", "unknown"))}, fh)
"""


@dataclass(frozen=True)
class _BonminOutcome:
    x: np.ndarray | None
    f: float | None
    status: str  # Bonmin's return status, or "crashed", "killed", "exception"
    log: str
    detail: str = ""


def _nlp_failures(log: str) -> tuple[int, int]:
    """Node NLPs that Ipopt did not solve, and those it called infeasible at a feasible point.

    Reads Bonmin's ``NLP0014I`` lines (number, status, value, iterations,
    time): a status other than ``OPT`` or ``INFEAS`` is a failure; ``INFEAS``
    with a value (the infeasibility Ipopt ended at) below 1e-6 is a suspect
    claim, the threshold below which Bonmin's own strong branching treats it
    as unknown. In the runs measured the suspects were children evaluated
    just after an incumbent of the same value was found (pruned by the
    cutoff, rightly), so only failures void a proof.
    """
    failed = suspect = 0
    for line in log.splitlines():
        if not line.startswith("NLP0014I"):
            continue
        fields = [t for t in line.split()[1:] if t != "*" and not _NUMBER.match(t)]
        status = fields[0] if fields else ""
        if status not in ("OPT", "INFEAS"):
            failed += 1
        elif status == "INFEAS":
            try:
                if abs(float(fields[1])) < 1e-6:
                    suspect += 1
            except (IndexError, ValueError):
                suspect += 1
    return failed, suspect


def _solve_bonmin(mm: MinlpModel, x0: np.ndarray, opts: dict[str, Any], *, isolate: bool = True,
                  kill_after: float | None = None) -> _BonminOutcome:
    """Run Bonmin on the model: in a child process (``isolate``) or in this one."""
    import casadi as ca

    xs = ca.vertcat(*mm.xs)
    full = {"discrete": mm.discrete, "print_time": False, "error_on_fail": False, **opts}
    bounds = dict(x0=[float(v) for v in x0], lbx=mm.lbx, ubx=mm.ubx, lbg=mm.lbg, ubg=mm.ubg)
    if not isolate:
        solver = ca.nlpsol("p2_minlp", "bonmin", {"x": xs, "f": mm.objective, "g": ca.vertcat(*mm.rows)}, full)
        log = io.StringIO()
        with contextlib.redirect_stdout(log):  # CasADi routes Bonmin's and Cbc's messages to sys.stdout
            out = solver(**bounds)
        stats = solver.stats()
        return _BonminOutcome(np.array(out["x"], dtype=float).reshape(-1), float(out["f"]),
                              str(stats.get("return_status", "unknown")), log.getvalue())
    F = ca.Function("p2_nlp", [xs], [mm.objective, ca.vertcat(*mm.rows)])
    job = {"nlp": F.serialize(), "n": mm.num_vars, "opts": full, **bounds}
    with tempfile.TemporaryDirectory(prefix="minlp-") as tmp:
        src, dst = os.path.join(tmp, "job.pkl"), os.path.join(tmp, "out.pkl")
        with open(src, "wb") as fh:
            pickle.dump(job, fh)
        try:
            proc = subprocess.run([sys.executable, "-c", _CHILD, src, dst], capture_output=True, text=True,
                                  timeout=kill_after)
        except subprocess.TimeoutExpired as exc:
            log = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
            return _BonminOutcome(None, None, "killed", log, f"still running after {kill_after:.0f} s; killed")
        if proc.returncode != 0 or not os.path.exists(dst):
            tail = (proc.stderr or "").strip().splitlines()[-1:] or [f"exit code {proc.returncode}"]
            kind = "crashed" if proc.returncode < 0 else "exception"
            return _BonminOutcome(None, None, kind, proc.stdout, f"exit code {proc.returncode}: {tail[0][:300]}")
        with open(dst, "rb") as fh:
            res = pickle.load(fh)
    return _BonminOutcome(np.array(res["x"], dtype=float), float(res["f"]), res["status"], proc.stdout)


def _model_feasible(mm: MinlpModel, x: np.ndarray, tol: float = 1e-6) -> bool:
    """Whether ``x`` is integral and meets every row and bound (a returned incumbent, not a stray point)."""
    import casadi as ca

    if not np.all(np.isfinite(x)):
        return False
    lbx, ubx = np.array(mm.lbx), np.array(mm.ubx)
    if np.any(x < lbx - tol) or np.any(x > ubx + tol):
        return False
    d = np.array(mm.discrete)
    if np.any(np.abs(x[d] - np.round(x[d])) > 1e-4):
        return False
    g = ca.Function("g", [ca.vertcat(*mm.xs)], [ca.vertcat(*mm.rows)])
    gv = np.array(g(x), dtype=float).reshape(-1)
    return bool(np.all(gv >= np.array(mm.lbg) - tol) and np.all(gv <= np.array(mm.ubg) + tol))


@dataclass(frozen=True)
class MinlpOptions(StageOptions):
    """The MINLP's options: the stage model's (``polygon`` and ``threads`` are ignored) and Bonmin's."""

    isolate: bool = option(True, "run Bonmin in a child process: a crash becomes a status, an overrun is killed",
                           bench=False)
    solver_options: Mapping[str, Any] | None = option(None, "Bonmin's (or Ipopt's) options, passed last")


def solve_minlp(instance: Instance, options: MinlpOptions | None = None, /, *,
                warm_start: StagePlan | None = None, progress: Callable[..., None] | None = None,
                **overrides: Any) -> SolveResult:
    """Solve the stage model of P2 with exact norms as a convex MINLP (Bonmin B-BB).

    ``options`` (or ``overrides``) are :class:`MinlpOptions`; they mean what
    they mean for :func:`formulations.solve.solve_stage_milp` where they
    apply. ``polygon`` and ``threads`` are ignored (exact norms; one
    thread), ``d_safe`` is not modelled (the plan is repaired by the
    verifier's path if it needs to be). ``warm_start``, a stage plan that fits
    the model, gives Ipopt its starting point and Bonmin a cutoff at its
    completion time (and is offered as a candidate). ``cuts`` adds the MILP's
    valid inequalities (with ``T_low`` and the proven tour bounds in region
    mode). ``refine`` also offers the MINLP plan re-optimised by
    :func:`formulations.refine.refine` (same structure, exact norms), which
    removes the ``eps`` of the smoothed flights and the solver's tolerance.
    ``isolate`` runs Bonmin in a child Python process (default): a crash of
    the native solver then becomes a status, and a search that overruns its
    time limit (Bonmin checks it only between nodes) is killed after
    ``2 time_limit + 60`` s. ``solver_options`` are passed to Bonmin last
    (Bonmin's or Ipopt's option names, without the ``bonmin.`` prefix).

    Returns a :class:`~formulations.solve.SolveResult` whose ``upper_bound`` is
    the best verified plan's completion time and whose ``lower_bound`` is
    :func:`proven_lower_bound` when B-BB proved optimality (``inf`` when it
    proved the model infeasible), else ``None``. Solver failures and time
    limits come back as a result with a status (``optimal``, ``feasible``,
    ``infeasible``, ``no_plan``, ``error``), never an exception; bad options
    raise :class:`~seamless.errors.InputError`.
    """
    from heuristics.bound import lower_bound as t_low_bound

    o = MinlpOptions.build(options, **overrides)
    if warm_start is None and o.warm_start is not None:
        from formulations.solve import load_stage_plan

        warm_start = load_stage_plan(o.warm_start, instance)
    assignment, time_limit, gap, stages = o.assignment, o.time_limit, o.gap, o.stages
    t0 = time.perf_counter()
    S = stages if stages is not None else max(instance.num_cps, 1)
    notes: list[str] = ["norms exact (polygon ignored); single-commodity flow"]
    if o.threads is not None:
        notes.append("threads ignored: Bonmin B-BB runs on one thread")
    if o.d_safe:
        notes.append("d_safe not modelled (nonconvex); plans breaking it are repaired or not counted")
    candidates: list[Candidate] = []
    best = BestPlan(instance, candidates, max_stages=S, motion_only=o.motion_only)
    t_low = tour_bounds = None
    if assignment == "region":  # T_low bounds every region plan: a certified floor even if Bonmin stops early
        lb = t_low_bound(instance)
        t_low, tour_bounds = lb.t_low, tuple(u.tour_lower_bound for u in lb.per_uav)
        if progress is not None:
            progress(bound=t_low, note="T_low")
    heuristic_candidates(instance, o.heuristics, best, notes, assignment=assignment, max_stages=S,
                         motion_only=o.motion_only)
    if progress is not None and best.plan is not None:
        progress(incumbent=best.T, note=", ".join(o.heuristics))
    cuts_t_low, cuts_tours = (t_low, tour_bounds) if o.cuts else (None, None)
    mm = build_minlp(instance, assignment=assignment, stages=S, motion_only=o.motion_only, cuts=o.cuts,
                     symmetry=o.symmetry, t_low=cuts_t_low, tour_bounds=cuts_tours)
    build_s = time.perf_counter() - t0
    offer = best.offer

    cutoff = None
    x0, unfit = initial_point(mm, warm_start)
    if warm_start is not None:
        if unfit is not None:
            notes.append(f"warm start from {warm_start.method} does not fit this model ({unfit}); not used")
            x0 = np.zeros(mm.num_vars)
        else:
            T_ws = warm_start.completion_time(instance)
            cutoff = T_ws + 1e-6 * max(1.0, T_ws) + 2 * ABS_GAP_S
            notes.append(f"warm-started from {warm_start.method} (T = {T_ws:.6f} s; Bonmin cutoff just above it)")
            offer(warm_start, f"warm start ({warm_start.method})")

    objective, plan, nodes = None, None, None
    t1 = time.perf_counter()
    kill_after = None if time_limit is None else 2.0 * time_limit + 60.0
    try:
        if progress is not None:
            progress(note="Bonmin B-BB: solving")
        opts_b = bonmin_options(mm, time_limit=time_limit, gap=gap, cutoff=cutoff, extra=o.solver_options)
        out = _solve_bonmin(mm, x0, opts_b, isolate=o.isolate, kill_after=kill_after)
    except Exception as exc:  # noqa: BLE001 - a solver failure is a result, not an exception
        msg = str(exc).strip().splitlines()
        out = _BonminOutcome(None, None, "exception", "", f"{type(exc).__name__}: {(msg or [''])[-1][:300]}")
    wall = time.perf_counter() - t1
    status_run, log, x = out.status, out.log, out.x
    if out.detail:
        notes.append(f"Bonmin {status_run}: {out.detail}")
    m_nodes = _NODES.findall(log)
    if m_nodes:
        nodes = int(m_nodes[-1][1])
    failures, _ = _nlp_failures(log)  # "suspect" INFEAS lines are nodes pruned at the cutoff: harmless
    if failures:
        notes.append(f"Ipopt failed on {failures} node NLP(s) (Bonmin log): optimality and infeasibility "
                     "claims are not trusted")
    if x is not None and _model_feasible(mm, x):
        objective = out.f * mm.time_unit
        plan = stage_plan_from_solution(mm, x, "minlp")
        if plan is None:
            notes.append("the incumbent's switched-on edges do not span at some stage; no plan read back")
    elif status_run in ("SUCCESS", "LIMIT_EXCEEDED"):
        notes.append(f"Bonmin returned {status_run} without an incumbent that meets the model")
    trusted = failures == 0
    proven = status_run == "SUCCESS" and objective is not None and trusted
    infeasible = status_run == "INFEASIBLE" and trusted
    m_best = _BEST_POSSIBLE.findall(log)
    if status_run not in ("SUCCESS", "INFEASIBLE") and m_best:
        notes.append(f"Bonmin ended with {status_run}; the last best possible bound in its log, "
                     f"{float(m_best[-1]) * mm.time_unit:.6f} s, is not certified here: lower_bound = None")
    elif status_run in ("SUCCESS", "INFEASIBLE") and not trusted:
        notes.append(f"Bonmin ended with {status_run}, but after failed node NLPs: lower_bound = None")
    offer(plan, "minlp")
    if o.refine and plan is not None:
        offer(refined(instance, plan, notes, "minlp+refine"), "minlp+refine")

    lower = None
    if proven:
        lower = max(0.0, proven_lower_bound(objective, gap))  # T >= 0 in any case
    elif infeasible:
        if cutoff is None:
            lower = math.inf
        else:  # nothing in the model below the cutoff, which is above the warm start's T
            lower = proven_lower_bound(warm_start.completion_time(instance), gap)
            notes.append("Bonmin found nothing below the warm start's cutoff: the warm start is optimal "
                         "up to the tolerances")
    bonmin_bound = lower
    if t_low is not None and (lower is None or (math.isfinite(lower) and t_low > lower)):
        lower = t_low  # certified for the region stage model whatever Bonmin did
    upper = best.T if best.plan is not None else None
    gap_v, status = close_sandwich(lower, upper, notes, infeasible=lower == math.inf,
                                   failed=status_run in ("exception", "crashed", "killed"),
                                   tol_abs=OPTIMAL_ABS_S, rel_gap=gap)
    run = MilpRun(
        variant="minlp", status=status_run, objective=objective,
        bound=None if bonmin_bound is None else float(bonmin_bound), nodes=nodes, wall_s=wall, build_s=build_s,
        stage_plan=plan, proven_optimal=proven, num_vars=mm.num_vars, num_binaries=mm.num_binaries,
        num_constraints=len(mm.rows),
    )
    opts = {"formulation": "minlp", "solver": _solver_version(), "algorithm": "B-BB", **o.to_dict(), "polygon": None,
            "stages": S, "flow": "single", "eps_m": EPS_M,
            "warm_start": None if warm_start is None else warm_start.method}
    return SolveResult(
        status=status, lower_bound=lower, upper_bound=upper, gap=gap_v, t_low=t_low, plan=best.plan,
        plan_source=best.source, runs=(run,), candidates=tuple(candidates), wall_s=time.perf_counter() - t0,
        options=opts, notes=tuple(notes), report=best.report,
    )


def _solver_version() -> str:
    try:
        import casadi

        return f"bonmin via casadi {casadi.__version__}"
    except ImportError:  # pragma: no cover
        return "bonmin via casadi (not installed)"


@register
class Minlp(Method):
    """The MINLP as a method."""

    name = "minlp"
    summary = "the convex MINLP of P2 with exact norms, CasADi + Bonmin B-BB"
    command = "solve"
    options_type = MinlpOptions
    makes_stage_plan = True

    def task_options(self, options: MinlpOptions, time_limit: float) -> MinlpOptions:
        """Bonmin gets 90 % of the task's limit (it runs in its own child process)."""
        o = super().task_options(options, time_limit)
        return dataclasses.replace(o, time_limit=0.9 * time_limit)

    def solve(self, instance: Instance, options: MinlpOptions, progress: Progress) -> Outcome:
        res = solve_minlp(instance, options, progress=progress)
        progress.report(incumbent=res.upper_bound, bound=res.lower_bound, note="minlp: done")
        return outcome_of(self.name, instance, res, f"p2-{options.assignment}")
