"""Solving the stage MILP with HiGHS, and the certified sandwich (MODEL.md section 8).

:func:`solve_milp` builds one variant, solves it with HiGHS through Pyomo's
current solver interface (``pyomo.contrib.solver``), and reads back its status,
incumbent, dual bound, nodes and the incumbent's stage plan. A solve stopped
by its time limit still returns whatever it had.

:func:`solve_stage_milp` is what ``seamless solve --formulation stage-milp``
runs. It solves the lower variant (its dual bound, with ``T_low`` in region
mode, is the certified lower bound) and the upper variant (its plans keep the
exact ranges and speed), optionally refines both structures with exact norms,
and takes the best *verified* plan among them and the heuristic plans that fit
the model as the upper bound:

    *certified, for the stage model with at most S_max stages (with or without
    motion-only stages, as stated) and one tree per transition*:
    ``lower = max(T_low, dual bound of the lower variant)`` (region; the dual
    bound alone in joint mode), ``upper`` = best verified completion time,
    ``gap = (upper - lower) / upper``.

A plan that breaks ``d_safe`` mid-transition is repaired by splitting the
transition (:mod:`heuristics.repair`); if repair fails it is not counted, and
the result says which happened to every candidate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable

import numpy as np
import pyomo.environ as pyo
from pyomo.contrib.solver.common.factory import SolverFactory
from pyomo.contrib.solver.common.results import TerminationCondition

from formulations.stage_milp import MilpOptions, StageModel, build_stage_milp
from heuristics.base import PlanningError
from seamless.errors import InputError
from seamless.instance import Instance
from seamless.plan import Stage, StagePlan, tree_paths
from seamless.verify import verify

OPTIMAL_GAP = 1e-5  # a certified gap this small (solver tolerances) is reported as "optimal"
from seamless.highs import highs_threads  # noqa: E402  (re-exported: formulations use it from here)



__all__ = ["OPTIMAL_GAP", "highs_threads", "MilpRun", "Candidate", "SolveResult", "lp_relaxation_bound", "solve_milp", "solve_stage_milp",
           "stage_plan_from_model"]


@dataclass(frozen=True)
class MilpRun:
    """One HiGHS solve of one variant."""

    variant: str
    status: str
    objective: float | None  # the incumbent's model objective
    bound: float | None  # HiGHS's dual bound
    nodes: int | None
    wall_s: float
    build_s: float
    stage_plan: StagePlan | None
    proven_optimal: bool
    num_vars: int
    num_binaries: int
    num_constraints: int

    @property
    def gap(self) -> float | None:
        if self.objective is None or self.bound is None or self.objective <= 0:
            return None
        return (self.objective - self.bound) / self.objective


@dataclass(frozen=True)
class Candidate:
    """A plan offered for the upper bound, and what became of it."""

    source: str
    completion_time: float | None  # exact, after repair if any; None if not counted
    counted: bool
    note: str


@dataclass(frozen=True)
class SolveResult:
    """The certified sandwich of one instance."""

    status: str
    lower_bound: float | None
    upper_bound: float | None
    gap: float | None
    t_low: float | None
    plan: StagePlan | None
    plan_source: str | None
    runs: tuple[MilpRun, ...]
    candidates: tuple[Candidate, ...]
    wall_s: float
    options: Mapping[str, Any]
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "lower_bound": self.lower_bound,
            "upper_bound": self.upper_bound,
            "gap": self.gap,
            "t_low": self.t_low,
            "plan_source": self.plan_source,
            "wall_s": self.wall_s,
            "options": dict(self.options),
            "runs": [
                {k: v for k, v in asdict(r).items() if k != "stage_plan"} | {"gap": r.gap} for r in self.runs
            ],
            "candidates": [asdict(c) for c in self.candidates],
            "notes": list(self.notes),
            "certificate": (
                "for the stage model with at most {S} stages ({mo} motion-only stages) and one tree per "
                "transition; lower = {lo}; upper = best verified plan".format(
                    S=self.options.get("stages"),
                    mo="with" if self.options.get("motion_only") else "without",
                    lo="max(T_low, dual bound of the lower variant)" if self.options.get("assignment") == "region"
                    else "dual bound of the lower variant",
                )
            ),
        }


# -- one MILP solve -----------------------------------------------------------------
def _count(model: pyo.ConcreteModel) -> tuple[int, int, int]:
    vars_ = list(model.component_data_objects(pyo.Var, active=True))
    nb = sum(1 for v in vars_ if v.is_binary())
    nc = sum(1 for _ in model.component_data_objects(pyo.Constraint, active=True))
    return len(vars_), nb, nc


def _tree_from(active: list[tuple[int, int]], M: int) -> tuple[tuple[int, int], ...] | None:
    """A BFS spanning tree from the BS over the switched-on edges, or ``None``."""
    adj: dict[int, list[int]] = {}
    for i, j in active:
        adj.setdefault(i, []).append(j)
        adj.setdefault(j, []).append(i)
    seen, order, tree = {0}, [0], []
    for n in order:
        for c in sorted(adj.get(n, [])):
            if c not in seen:
                seen.add(c)
                order.append(c)
                tree.append((n, c))
    return tuple(tree) if len(seen) == M + 1 else None


def stage_plan_from_model(sm: StageModel, method: str) -> StagePlan | None:
    """The stage plan of the loaded solution; slots that change nothing are dropped."""
    m_, inst, S = sm.model, sm.instance, sm.num_stages
    M = inst.num_uavs
    stages = []
    for s in range(S):
        xy = np.array([[pyo.value(m_.q[m, s, 0]), pyo.value(m_.q[m, s, 1])] for m in range(M)])
        serve = tuple(sorted((m, k) for (m, k) in m_.Y if pyo.value(m_.y[m, k, s]) > 0.5))
        for m, k in serve:  # exactly at the CP: the solver meets equalities only to its tolerance
            xy[m] = inst.cp_xy[k]
        tree = _tree_from([e for e in m_.E if pyo.value(m_.a[e, s]) > 0.5], M)
        if tree is None:
            return None
        stages.append(Stage(xy, serve, tree))
    keep = [st for i, st in enumerate(stages)
            if st.serve or not np.allclose(st.xy, stages[i - 1].xy, atol=1e-6)]
    keep = keep or stages[:1]
    return StagePlan(tuple(keep), method=method, assignment=sm.options.assignment)


def _warm_start(opt, sm: StageModel, plan: StagePlan) -> bool:
    """Give HiGHS the plan as a MIP start (:func:`push_mip_start`); ``False`` if it does not fit the model."""
    m_, inst, S = sm.model, sm.instance, sm.num_stages
    if len(plan.stages) > S:
        return False
    M = inst.num_uavs
    real = list(plan.stages)
    k0 = next((s for s, st in enumerate(real) if any(k == 0 for _, k in st.serve)), 0)
    real = real[k0:] + real[:k0]  # the symmetry breaking puts CP 0 in slot 0 ...
    stages = real + [Stage(real[-1].xy, (), real[-1].tree)] * (S - len(real))  # ... and empty slots last
    fixed = {id(v): (v, v.value) for v in m_.component_data_objects(pyo.Var) if v.fixed}
    for v in m_.component_data_objects(pyo.Var):
        v.set_value(0.0, skip_validation=True)
    tau = StagePlan(tuple(stages)).hovers(inst)
    fly = StagePlan(tuple(stages)).flights(inst)
    for s, st in enumerate(stages):
        for m in range(M):
            for c in range(2):
                m_.q[m, s, c].set_value(float(st.xy[m, c]), skip_validation=True)
        for m, k in st.serve:
            if (m, k) not in m_.Y:
                return False
            m_.y[m, k, s].set_value(1.0)
        for m in range(M):
            served = [k for mm, k in st.serve if mm == m]
            base = inst.cp_xy[served[0]] if served else np.zeros(2)
            for c in range(2):
                m_.w[m, s, c].set_value(float(st.xy[m, c] - base[c]), skip_validation=True)
        m_.tau[s].set_value(float(tau[s]), skip_validation=True)
        m_.f[s].set_value(float(fly[s]) / sm.options.shrink, skip_validation=True)
        edges = {tuple(sorted(e)) for e in st.tree}
        for e in m_.E:
            m_.a[e, s].set_value(1.0 if e in edges else 0.0)
        paths = tree_paths(edges, M)  # route the flows along the tree
        if paths is None:
            return False
        if not hasattr(m_, "g"):  # backhaul dropped
            m_.used[s].set_value(1.0 if s < len(plan.stages) else 0.0)
            continue
        for o, path in enumerate(paths):
            for p, node in path:
                if sm.options.flow == "multi":
                    m_.g[o, p, node, s].set_value(1.0)
                else:
                    m_.g[p, node, s].set_value(pyo.value(m_.g[p, node, s]) + 1.0)
        m_.used[s].set_value(1.0 if s < len(plan.stages) else 0.0)
    for v, x in fixed.values():  # fixed variables keep their values (naive big-M fixes w; no backhaul fixes a)
        v.set_value(x, skip_validation=True)
    push_mip_start(opt, m_)
    return True


def push_mip_start(opt, model: pyo.ConcreteModel) -> None:
    """Hand the model's current variable values (``None`` as 0) to HiGHS as a MIP start.

    Uses the persistent interface's column map (``_pyomo_var_to_solver_var_map``)
    to pass a full primal vector to ``Highs.setSolution``.
    """
    import highspy

    opt.set_instance(model)
    vmap = opt._pyomo_var_to_solver_var_map
    col = [0.0] * len(vmap)
    for v in model.component_data_objects(pyo.Var):
        idx = vmap.get(id(v))
        if idx is not None:
            col[idx] = float(v.value if v.value is not None else 0.0)
    sol = highspy.HighsSolution()
    sol.col_value = col
    sol.value_valid = True
    opt._solver_model.setSolution(sol)


def _tangent_cuts(sm: StageModel, tol: float = 1e-6) -> int:
    """Outer-approximation cuts where the loaded solution breaks an exact norm.

    The lower variant's polygons admit vectors up to ``1 / cos(pi / J)`` longer
    than the disk. Where the solution has a flight ``d`` with
    ``||d|| > v_max f_s`` or a switched-on edge ``v`` with ``||v|| > r``, the
    tangent of the disk in the direction ``u = d / ||d||`` is added:
    ``u . d <= v_max f_s``, or ``u . v <= r + M_u (1 - a)`` with ``M_u`` the
    exact maximum of ``u . v`` over the box less ``r``. A tangent plane of a
    disk holds for every point of it, so each cut is valid for the exact
    model and the model stays a relaxation of it. Returns the number added.
    """
    m_, inst, S = sm.model, sm.instance, sm.num_stages
    if not hasattr(m_, "oa"):
        m_.oa = pyo.ConstraintList()
    lo, hi = sm.box
    bs = np.asarray(inst.bs, float)
    val = lambda x: float(pyo.value(x))  # noqa: E731
    pos = lambda i, t: bs if i == 0 else np.array([val(m_.q[i - 1, t, 0]), val(m_.q[i - 1, t, 1])])  # noqa: E731
    added = 0
    for m in range(inst.num_uavs):
        for s in range(S):
            t = (s + 1) % S
            d = pos(m + 1, t) - pos(m + 1, s)
            n = float(np.hypot(*d))
            if n > inst.v_max * val(m_.f[s]) * (1 + tol) + tol:
                u = d / n
                m_.oa.add(float(u[0]) * (m_.q[m, t, 0] - m_.q[m, s, 0]) + float(u[1]) * (m_.q[m, t, 1] - m_.q[m, s, 1])
                          <= inst.v_max * m_.f[s])
                added += 1
    for (i, j) in sm.edges:
        r = inst.range_between(i, j)
        for s in range(S):
            if val(m_.a[(i, j), s]) < 0.5:
                continue
            for t in (s, (s + 1) % S):
                v = pos(i, t) - pos(j, t)
                n = float(np.hypot(*v))
                if n <= r * (1 + tol) + tol:
                    continue
                u = v / n
                if i == 0:
                    top = sum(max(u[c] * (bs[c] - lo[c]), u[c] * (bs[c] - hi[c])) for c in range(2))
                else:
                    top = abs(u[0]) * (hi[0] - lo[0]) + abs(u[1]) * (hi[1] - lo[1])
                node = lambda k, c: float(bs[c]) if k == 0 else m_.q[k - 1, t, c]  # noqa: E731
                lhs = float(u[0]) * (node(i, 0) - node(j, 0)) + float(u[1]) * (node(i, 1) - node(j, 1))
                m_.oa.add(lhs <= r + max(float(top) - r, 0.0) * (1 - m_.a[(i, j), s]))
                added += 1
    return added


def solve_milp(instance: Instance, options: MilpOptions, *, time_limit: float | None = None,
               gap: float | None = None, threads: int | None = None,
               warm_start: StagePlan | None = None, mps_path: str | None = None,
               oa_rounds: int = 0, highs_options: Mapping[str, Any] | None = None) -> tuple[MilpRun, list[str]]:
    """Build and solve one variant with HiGHS; returns the run and notes.

    With ``oa_rounds > 0`` (lower variant only) the solve is repeated, each
    time with the tangent cuts of :func:`_tangent_cuts` at the last solution,
    until no exact norm is broken, the rounds run out or the time limit (for
    all rounds together) is spent. Every round's model is a relaxation of the
    exact model, so the best dual bound of any round is a valid lower bound.
    ``highs_options`` are passed to HiGHS as they are (``solver_options``).
    """
    notes: list[str] = []
    t0 = time.perf_counter()
    sm = build_stage_milp(instance, options)
    notes.extend(sm.notes)
    build_s = time.perf_counter() - t0
    if mps_path is not None:
        sm.model.write(str(mps_path), format="mps", io_options={"symbolic_solver_labels": False})
    nv, nb, nc = _count(sm.model)
    opt = SolverFactory("highs")
    t1 = time.perf_counter()
    best_bound, res, tc, rounds, total_nodes = None, None, None, 0, 0
    plan = None
    while True:
        if warm_start is not None:
            ok = _warm_start(opt, sm, warm_start)
            if rounds == 0:
                notes.append(f"warm-started from {warm_start.method}" if ok
                             else f"warm start from {warm_start.method} does not fit this model; not used")
        left = None if time_limit is None else max(time_limit - (time.perf_counter() - t1), 0.01)
        res = opt.solve(
            sm.model,
            time_limit=left,
            rel_gap=0.0 if gap is None else gap,
            abs_gap=1e-9 if gap is None else None,
            threads=highs_threads(threads),
            load_solutions=False,
            raise_exception_on_nonoptimal_result=False,
            **({"solver_options": dict(highs_options)} if highs_options else {}),
        )
        tc = res.termination_condition
        total_nodes += int(getattr(res.extra_info, "mip_node_count", 0) or 0)
        bound = res.objective_bound
        if tc == TerminationCondition.provenInfeasible:
            bound = math.inf
        if bound is not None:
            best_bound = bound if best_bound is None else max(best_bound, bound)
        if res.incumbent_objective is None:
            break
        res.solution_loader.load_vars()
        plan = stage_plan_from_model(sm, f"stage-milp-{options.variant}")
        rounds += 1
        if options.variant != "lower" or rounds > oa_rounds or tc != TerminationCondition.convergenceCriteriaSatisfied:
            break
        if time_limit is not None and time.perf_counter() - t1 >= time_limit:
            break
        if _tangent_cuts(sm) == 0:
            break
    if oa_rounds and options.variant == "lower":
        notes.append(f"{rounds} solve rounds with {len(sm.model.oa) if hasattr(sm.model, 'oa') else 0} tangent cuts")
    wall = time.perf_counter() - t1
    proven = tc == TerminationCondition.convergenceCriteriaSatisfied and (gap is None or gap == 0)
    run = MilpRun(
        variant=options.variant,
        status=tc.name,
        objective=res.incumbent_objective,
        bound=None if best_bound is None else float(best_bound),
        nodes=total_nodes,
        wall_s=wall,
        build_s=build_s,
        stage_plan=plan,
        proven_optimal=proven,
        num_vars=nv,
        num_binaries=nb,
        num_constraints=nc,
    )
    return run, notes


def lp_relaxation_bound(instance: Instance, options: MilpOptions, *, threads: int | None = None,
                        time_limit: float | None = None) -> float | None:
    """The optimum of the model's LP relaxation (every binary relaxed to ``[0, 1]``), HiGHS's
    bound before presolve, cuts and branching; ``None`` if it did not solve."""
    sm = build_stage_milp(instance, options)
    pyo.TransformationFactory("core.relax_integer_vars").apply_to(sm.model)
    opt = SolverFactory("highs")
    res = opt.solve(sm.model, time_limit=time_limit, threads=highs_threads(threads), load_solutions=False,
                    raise_exception_on_nonoptimal_result=False)
    if res.termination_condition != TerminationCondition.convergenceCriteriaSatisfied:
        return None
    return float(res.incumbent_objective)


# -- the sandwich -----------------------------------------------------------------------
def _count_plan(instance: Instance, plan: StagePlan, source: str, candidates: list[Candidate]):
    """Verify (repairing ``d_safe`` if needed); record the candidate; return the plan if counted."""
    from heuristics.repair import repair_separation

    report = verify(instance, plan)
    if report.feasible:
        candidates.append(Candidate(source, report.completion_time, True, "verified"))
        return plan, report.completion_time
    kinds = {v.kind for v in report.violations}
    if kinds == {"separation"}:
        try:
            fixed, n = repair_separation(instance, plan)
        except PlanningError as exc:
            candidates.append(Candidate(source, None, False, f"breaks d_safe mid-transition; repair failed ({exc}); not counted"))
            return None, None
        rep = verify(instance, fixed)
        if rep.feasible:
            candidates.append(Candidate(source, rep.completion_time, True, f"d_safe repaired with {n} motion-only stages"))
            return fixed, rep.completion_time
    first = report.violations[0]
    candidates.append(Candidate(source, None, False, f"infeasible ({', '.join(sorted(kinds))}; first: {first.detail}); not counted"))
    return None, None


class BestPlan:
    """The best verified plan offered so far, and every candidate's fate."""

    def __init__(self, instance: Instance, candidates: list[Candidate]) -> None:
        self.instance, self.candidates = instance, candidates
        self.plan: StagePlan | None = None
        self.T = math.inf
        self.source: str | None = None

    def offer(self, plan: StagePlan | None, source: str) -> None:
        """Verify ``plan`` (repairing ``d_safe`` if needed) and keep it if it is the best so far."""
        if plan is None:
            return
        p, T = _count_plan(self.instance, plan, source, self.candidates)
        if p is not None and T < self.T - 1e-9:
            self.plan, self.T, self.source = p, T, source


def solve_stage_milp(
    instance: Instance,
    *,
    assignment: str = "region",
    time_limit: float | None = None,
    gap: float | None = None,
    threads: int | None = None,
    polygon: int = 32,
    stages: int | None = None,
    flow: str = "multi",
    d_safe: bool = False,
    motion_only: bool = True,
    cuts: bool = True,
    symmetry: bool = True,
    refine: bool = True,
    warm_start: StagePlan | None = None,
    heuristics: tuple[str, ...] = ("pmtp", "cstp"),
    variants: tuple[str, ...] = ("lower", "upper"),
    oa_rounds: int = 10,
    big_m: str = "tight",
    hover_sync: bool = False,
    segment_cuts: int = 0,
    use_warm_start: bool = True,
    use_tour_bounds: bool = True,
    highs_options: Mapping[str, Any] | None = None,
    backhaul: bool = True,
    conflicts: bool = False,
    hover_conflict: bool = True,
    joint_bounds: bool = False,
    progress: Callable[..., None] | None = None,
) -> SolveResult:
    """The certified sandwich of the stage model (module docstring).

    ``time_limit`` applies to each MILP solve. ``warm_start`` (default: the
    PMTP plan in region mode) seeds the lower variant, whose polygons admit
    every plan with exact ranges; ``use_warm_start=False`` gives HiGHS no start.
    ``big_m``, ``hover_sync`` and ``segment_cuts`` are :class:`MilpOptions`'s;
    ``use_tour_bounds=False`` keeps ``T_low`` and the tour bounds out of the
    model (they still enter the certified lower bound in region mode).
    ``highs_options`` go to HiGHS as they are. ``backhaul=False`` drops the
    range rows and flows (a relaxation: its dual bound is still a valid lower
    bound; its plans are not, and fail verification if offered). The plain big-M model of the
    formulation-strength benchmark is ``flow="single", cuts=False,
    symmetry=False, oa_rounds=0, big_m="naive", use_warm_start=False``.
    ``progress(incumbent=..., bound=..., note=...)``, if given, hears the best
    verified plan and the certified lower bound as each becomes known (``T_low``,
    each heuristic, each variant), so a caller that is stopped still has them.
    """
    from heuristics.base import run_method
    from heuristics.bound import lower_bound as t_low_bound

    if time_limit is not None and not time_limit > 0:
        raise InputError("time_limit", time_limit, "must be positive")
    if gap is not None and not 0 <= gap < 1:
        raise InputError("gap", gap, "must be in [0, 1)")
    if threads is not None and threads < 1:
        raise InputError("threads", threads, "must be at least 1")
    t0 = time.perf_counter()
    S = stages if stages is not None else max(instance.num_cps, 1)
    notes: list[str] = []
    candidates: list[Candidate] = []
    best = BestPlan(instance, candidates)
    offer = best.offer

    def tell(note: str, bound: float | None = None) -> None:
        if progress is not None:
            progress(incumbent=best.T if best.plan is not None else None, bound=bound, note=note)

    t_low = None
    tour_bounds = None
    if assignment == "region":
        lb = t_low_bound(instance)
        t_low, tour_bounds = lb.t_low, tuple(u.tour_lower_bound for u in lb.per_uav)
        tell("T_low", t_low if lb.certified else None)
    heur_plans: dict[str, StagePlan] = {}
    for name in heuristics:
        try:
            res = run_method(name, instance)
        except PlanningError as exc:
            notes.append(f"{name}: {exc}")
            continue
        if res.stage_plan is None:
            candidates.append(Candidate(name, res.times.completion_time, False, "not a stage plan: does not fit the model"))
            continue
        sp = res.stage_plan
        if assignment == "joint":
            sp = replace(sp, assignment="joint")  # a region plan is a joint plan too
        if len(sp.stages) > S:
            candidates.append(Candidate(name, res.times.completion_time, False,
                                        f"{len(sp.stages)} stages > S_max = {S}: does not fit the model"))
            continue
        if not motion_only and any(not st.serve for st in sp.stages):
            candidates.append(Candidate(name, res.times.completion_time, False,
                                        "has motion-only stages, which this model forbids"))
            continue
        heur_plans[name] = sp
        offer(sp, name)
        tell(name)
    base = MilpOptions(assignment=assignment, stages=S, polygon=polygon, flow=flow, d_safe=d_safe,
                       motion_only=motion_only, cuts=cuts, symmetry=symmetry,
                       t_low=t_low if use_tour_bounds else None, tour_bounds=tour_bounds if use_tour_bounds else None,
                       big_m=big_m, hover_sync=hover_sync, segment_cuts=segment_cuts, backhaul=backhaul,
                       conflicts=conflicts, hover_conflict=hover_conflict, joint_bounds=joint_bounds)
    runs: list[MilpRun] = []
    start = (warm_start if warm_start is not None else heur_plans.get("pmtp")) if use_warm_start else None
    for variant in variants:
        run, n = solve_milp(instance, replace(base, variant=variant), time_limit=time_limit, gap=gap,
                            threads=threads, warm_start=start if variant == "lower" else None,
                            oa_rounds=oa_rounds if variant == "lower" else 0, highs_options=highs_options)
        notes.extend(f"{variant}: {x}" for x in n)
        runs.append(run)
        if run.stage_plan is not None:
            if variant == "upper":
                offer(run.stage_plan, "upper")
            if refine:
                offer(_refined(instance, run.stage_plan, notes, f"{variant}+refine"), f"{variant}+refine")
        tell(variant, run.bound if variant == "lower" else None)  # the lower variant's dual bound is valid
    if refine:
        for name, sp in heur_plans.items():
            offer(_refined(instance, sp, notes, f"{name}+refine"), f"{name}+refine")
    lower_run = next((r for r in runs if r.variant == "lower"), None)
    lower = None
    if lower_run is not None and lower_run.bound is not None:
        lower = lower_run.bound
    if t_low is not None:
        lower = t_low if lower is None else max(lower, t_low)
    upper = best.T if best.plan is not None else None
    gap_v = None
    if lower is not None and upper is not None and upper > 0:
        gap_v = max(0.0, (upper - lower) / upper)
    if upper is not None and lower is not None and lower > upper + 1e-6 * max(1.0, upper):
        notes.append(f"WARNING: lower bound {lower:.6f} exceeds upper bound {upper:.6f}")
    if upper is not None and gap_v is not None and gap_v <= OPTIMAL_GAP:
        status = "optimal"
    elif upper is not None:
        status = "feasible"
    elif lower_run is not None and lower_run.status == "provenInfeasible":
        status = "infeasible"
    else:
        status = "no_plan"
    opts = dict(formulation="stage-milp", assignment=assignment, time_limit=time_limit, gap=gap, threads=threads,
                polygon=polygon, stages=S, flow=flow, d_safe=d_safe, motion_only=motion_only, cuts=cuts,
                symmetry=symmetry, refine=refine, warm_start=start.method if start is not None else None,
                oa_rounds=oa_rounds, big_m=big_m, hover_sync=hover_sync, segment_cuts=segment_cuts,
                use_tour_bounds=use_tour_bounds, highs_options=dict(highs_options or {}), backhaul=backhaul,
                conflicts=conflicts, hover_conflict=hover_conflict, joint_bounds=joint_bounds)
    return SolveResult(
        status=status, lower_bound=lower, upper_bound=upper, gap=gap_v, t_low=t_low, plan=best.plan,
        plan_source=best.source, runs=tuple(runs), candidates=tuple(candidates),
        wall_s=time.perf_counter() - t0, options=opts, notes=tuple(notes),
    )


def _refined(instance: Instance, plan: StagePlan, notes: list[str], label: str) -> StagePlan | None:
    try:
        from formulations.refine import refine
    except ModuleNotFoundError:
        notes.append(f"{label}: refinement unavailable (formulations.refine missing)")
        return None
    try:
        res = refine(instance, plan)
    except InputError as exc:
        notes.append(f"{label}: not refined ({exc})")
        return None
    if not res.success:
        notes.append(f"{label}: refinement failed ({res.status})")
        return None
    return replace(res.stage_plan, method=label)
