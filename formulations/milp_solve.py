"""One stage-MILP variant on HiGHS: build, warm start, solve, outer-approximation rounds, read back.

:func:`solve_milp` builds one variant (:func:`formulations.stage_milp.build_stage_milp`),
solves it with HiGHS through Pyomo's current solver interface
(``pyomo.contrib.solver``), and reads back its status, incumbent, dual bound,
nodes and the incumbent's stage plan. A solve stopped by its time limit still
returns whatever it had. :func:`push_mip_start` hands HiGHS a MIP start (the
stage MILP's and the time-indexed MILP's); :func:`tree_from` reads a backhaul
tree from the switched-on edges (both MILPs).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import pyomo.environ as pyo
from pyomo.contrib.solver.common.factory import SolverFactory
from pyomo.contrib.solver.common.results import TerminationCondition

from formulations.results import MilpRun, count_model
from formulations.stage_milp import MilpOptions, StageModel, build_stage_milp
from seamless.highs import highs_threads
from seamless.instance import Instance
from seamless.plan import Stage, StagePlan, tree_paths

__all__ = ["highs_solve", "solve_milp", "push_mip_start", "tree_from", "stage_plan_from_model", "tangent_cuts",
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


def highs_solve(opt, model: pyo.ConcreteModel, *, time_limit: float | None, gap: float | None,
                threads: int | None, highs_options: Mapping[str, Any] | None = None):
    """One HiGHS solve of ``model`` with the project's rule for gaps: relative ``gap``, or 0 (and an absolute
    1e-9) to prove optimality; results are not loaded (``res.solution_loader`` does that)."""
    return opt.solve(model, time_limit=time_limit, rel_gap=0.0 if gap is None else gap,
                     abs_gap=1e-9 if gap is None else None, threads=highs_threads(threads), load_solutions=False,
                     raise_exception_on_nonoptimal_result=False,
                     **({"solver_options": dict(highs_options)} if highs_options else {}))


class _RootBound:
    """HiGHS's dual bound when its branch-and-bound leaves the root node, heard through its MIP callback.

    HiGHS reports, at every MIP interrupt check, the nodes it has searched and
    its dual bound. The root bound is the last bound reported while no node
    has been searched yet: the LP bound after presolve, root cuts and any root
    restart. A solve that never leaves the root (solved there, or stopped by a
    limit) has its final bound as its root bound. Subscribing goes through
    highspy's own callback list, so other listeners on the same solver keep theirs.
    """

    def __init__(self, highs) -> None:
        import highspy

        self.bound: float | None = None
        self.left_root = False
        self._hook = highs.callbacks[int(highspy.cb.HighsCallbackType.kCallbackMipInterrupt)]
        self._hook.subscribe(self._hear)

    def _hear(self, event) -> None:
        out = event.data_out
        if out.mip_node_count > 0:
            self.left_root = True
        elif not self.left_root and math.isfinite(out.mip_dual_bound):
            self.bound = float(out.mip_dual_bound)

    def close(self, final: float | None) -> float | None:
        """Stop listening; the root bound (``final`` if the search never left the root)."""
        self._hook.unsubscribe(self._hear)
        return self.bound if self.left_root else final


def solve_milp(instance: Instance, options: MilpOptions, *, time_limit: float | None = None,
               gap: float | None = None, threads: int | None = None,
               warm_start: StagePlan | None = None, mps_path: str | None = None,
               oa_rounds: int = 0, highs_options: Mapping[str, Any] | None = None) -> tuple[MilpRun, list[str]]:
    """Build and solve one variant with HiGHS; returns the run and notes.

    With ``oa_rounds > 0`` (lower variant only) the solve is repeated, each
    time with the tangent cuts of :func:`tangent_cuts` at the last solution,
    until no exact norm is broken, the rounds run out or the time limit (for
    all rounds together) is spent. Every round's model is a relaxation of the
    exact model, so the best dual bound of any round is a valid lower bound.
    ``highs_options`` are passed to HiGHS as they are (``solver_options``).
    The run records HiGHS's root bound too (``MilpRun.root_bound``, :class:`_RootBound`;
    with rounds, the best round's), so that what the search added beyond the
    root is measured rather than inferred.
    """
    notes: list[str] = []
    t0 = time.perf_counter()
    sm = build_stage_milp(instance, options)
    notes.extend(sm.notes)
    build_s = time.perf_counter() - t0
    if mps_path is not None:
        sm.model.write(str(mps_path), format="mps", io_options={"symbolic_solver_labels": False})
    nv, nb, nc = count_model(sm.model)
    opt = SolverFactory("highs")
    t1 = time.perf_counter()
    best_bound, root_bound, res, tc, rounds, total_nodes = None, None, None, None, 0, 0
    plan = None
    while True:
        if warm_start is not None:
            ok = _warm_start(opt, sm, warm_start)
            if rounds == 0:
                notes.append(f"warm-started from {warm_start.method}" if ok
                             else f"warm start from {warm_start.method} does not fit this model; not used")
        left = None if time_limit is None else max(time_limit - (time.perf_counter() - t1), 0.01)
        if getattr(opt, "_model", None) is not sm.model:  # as Pyomo's solve() would, so that the callback
            opt.set_instance(sm.model)                    # listens to the solver that runs
        root = _RootBound(opt._solver_model)
        res = highs_solve(opt, sm.model, time_limit=left, gap=gap, threads=threads, highs_options=highs_options)
        tc = res.termination_condition
        total_nodes += int(getattr(res.extra_info, "mip_node_count", 0) or 0)
        bound = res.objective_bound
        if tc == TerminationCondition.provenInfeasible:
            bound = math.inf
        rb = root.close(bound)
        if rb is not None:  # each round's root bound; the best over the rounds, as for the final bound
            root_bound = rb if root_bound is None else max(root_bound, rb)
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
        if tangent_cuts(sm) == 0:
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
        root_bound=None if root_bound is None else float(root_bound),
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
