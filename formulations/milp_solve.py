"""One stage-MILP variant on a MILP solver: build, warm start, solve, outer-approximation rounds, read back.

:func:`solve_milp` builds one variant (:func:`formulations.stage_milp.build_stage_milp`),
solves it with HiGHS, SCIP or CBC (:func:`formulations.mip_solvers.solve_model`,
which loads the incumbent back into the model), and reads back its status,
incumbent, dual bound, root bound, nodes, trace and the incumbent's stage plan.
A solve stopped by its time limit still returns whatever it had.
:func:`set_warm_start` sets the model's variables to a stage plan (the MIP
start); :func:`tree_from` reads a backhaul tree from the switched-on edges
(both MILPs).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pyomo.environ as pyo
from pyomo.contrib.solver.common.factory import SolverFactory
from pyomo.contrib.solver.common.results import TerminationCondition

from formulations.results import MilpRun, count_model, verdict
from formulations.stage_milp import MilpOptions, StageModel, along, build_stage_milp, range_big_m
from seamless.errors import InputError
from seamless.highs import highs_threads
from seamless.instance import Instance
from seamless.plan import Stage, StagePlan, tree_paths

__all__ = ["solve_milp", "set_warm_start", "tree_from", "stage_plan_from_model", "tangent_cuts",
           "lp_relaxation_bound"]


def tree_from(active: list[tuple[int, int]], M: int) -> tuple[tuple[int, int], ...] | None:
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
        tree = tree_from([e for e in m_.E if pyo.value(m_.a[e, s]) > 0.5], M)
        if tree is None:
            return None
        stages.append(Stage(xy, serve, tree))
    keep = [st for i, st in enumerate(stages)
            if st.serve or not np.allclose(st.xy, stages[i - 1].xy, atol=1e-6)]
    keep = keep or stages[:1]
    return StagePlan(tuple(keep), method=method, assignment=sm.options.assignment)


def set_warm_start(sm: StageModel, plan: StagePlan) -> bool:
    """Set the model's variables to the plan (a MIP start for any solver); ``False`` if it does not fit the model."""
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
    return True


def tangent_cuts(sm: StageModel, tol: float = 1e-6) -> int:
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
                top = range_big_m(u, i, sm.box, bs)
                m_.oa.add(along(m_, inst, u, i, j, t) <= r + max(top - r, 0.0) * (1 - m_.a[(i, j), s]))
                added += 1
    return added


def solve_milp(instance: Instance, options: MilpOptions, *, time_limit: float | None = None,
               gap: float | None = None, threads: int | None = None,
               warm_start: StagePlan | None = None, mps_path: str | None = None,
               oa_rounds: int = 0, highs_options: Mapping[str, Any] | None = None, solver: str = "highs",
               progress: Callable[..., None] | None = None) -> tuple[MilpRun, list[str]]:
    """Build and solve one variant with ``solver`` (``formulations.mip_solvers``); returns the run and notes.

    With ``oa_rounds > 0`` (lower variant only) the solve is repeated, each
    time with the tangent cuts of :func:`tangent_cuts` at the last solution,
    until no exact norm is broken, the rounds run out or the time limit (for
    all rounds together) is spent. Every round's model is a relaxation of the
    exact model, so the best dual bound of any round is a valid lower bound;
    the run's trace joins the rounds' (times from the first round's start),
    and its root bound is the best round's. ``highs_options`` go to HiGHS as
    they are. ``mps_path`` keeps the first round's model file.
    ``progress(bound=...)`` hears the lower variant's dual bound as it rises
    (the only value of a variant that is valid as it stands: incumbents are
    verified only once read back).
    """
    from formulations.mip_solvers import solve_model

    if highs_options and solver != "highs":
        raise InputError("highs_options", dict(highs_options), f"options of HiGHS, but the solver is {solver}")
    notes: list[str] = []
    t0 = time.perf_counter()
    sm = build_stage_milp(instance, options)
    notes.extend(sm.notes)
    build_s = time.perf_counter() - t0
    nv, nb, nc = count_model(sm.model)
    t1 = time.perf_counter()
    best_bound = root_bound = res = None
    rounds = total_nodes = 0
    plan = None
    trace: list[tuple[float, float | None, float | None]] = []
    overhead = 0.0
    hear = None
    if progress is not None and options.variant == "lower":
        hear = lambda incumbent=None, bound=None: progress(bound=bound, note=f"lower variant ({solver})")  # noqa: E731
    while True:
        ok = False
        if warm_start is not None:
            ok = set_warm_start(sm, warm_start)
            if rounds == 0:
                notes.append(f"warm-started from {warm_start.method}" if ok
                             else f"warm start from {warm_start.method} does not fit this model; not used")
        spent = time.perf_counter() - t1
        left = None if time_limit is None else max(time_limit - spent, 0.01)
        res = solve_model(sm.model, solver, time_limit=left, gap=gap, threads=threads, mip_start=ok,
                          mps_path=mps_path if rounds == 0 else None, options=highs_options, progress=hear)
        overhead += res.export_s + res.load_s
        trace.extend((spent + p.t, p.incumbent, p.bound) for p in res.trace)
        total_nodes += int(res.nodes or 0)
        notes.extend(f"{solver}: {n}" for n in res.notes)
        bound = res.bound
        if bound is not None:
            best_bound = bound if best_bound is None else max(best_bound, bound)
        if res.root_bound is not None:
            root_bound = res.root_bound if root_bound is None else max(root_bound, res.root_bound)
        if res.objective is None:
            break
        plan = stage_plan_from_model(sm, f"stage-milp-{options.variant}")
        rounds += 1
        if options.variant != "lower" or rounds > oa_rounds or res.status != "optimal":
            break
        if time_limit is not None and time.perf_counter() - t1 >= time_limit:
            break
        if tangent_cuts(sm) == 0:
            break
    if oa_rounds and options.variant == "lower":
        notes.append(f"{rounds} solve rounds with {len(sm.model.oa) if hasattr(sm.model, 'oa') else 0} tangent cuts")
    run = MilpRun(
        variant=options.variant,
        status=res.status,
        objective=res.objective,
        bound=None if best_bound is None else float(best_bound),
        nodes=total_nodes,
        wall_s=time.perf_counter() - t1,
        build_s=build_s,
        stage_plan=plan,
        proven_optimal=res.proven_optimal,
        plan_verdict=verdict(instance, plan),
        num_vars=nv,
        num_binaries=nb,
        num_constraints=nc,
        solver=solver,
        solver_version=res.version,
        solver_status=res.solver_status,
        root_bound=root_bound,
        overhead_s=overhead,
        trace=tuple(trace),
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
