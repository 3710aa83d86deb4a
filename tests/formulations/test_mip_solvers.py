"""The same models on HiGHS, SCIP and CBC (formulations/mip_solvers) on tiny instances (CI).

A solver whose package is not installed is skipped with the reason, which names
the extra to install; ``bash install.sh`` installs all three, so CI skips none.
Every solve uses one thread and a time limit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pyomo.environ as pyo
import pytest

from formulations.mip_solvers import SOLVERS, available, max_violation, solve_model, solver_class
from formulations.mip_solvers.base import Recorder
from formulations.milp_solve import solve_milp, stage_plan_from_model
from formulations.stage_milp import MilpOptions, build_stage_milp
from formulations.time_grid import grid_from_stage_plan
from formulations.time_milp import TimeMilpOptions, build_time_milp, grid_from_model
from heuristics.base import run_method
from heuristics.bound import lower_bound
from seamless.errors import InputError
from seamless.generate import generate_instance
from seamless.verify import verify

TOL = 1e-6  # relative agreement of optima across solvers (as benchmarks/cross_check.py)


def need(solver: str) -> None:
    reason = available(solver)
    if reason is not None:
        pytest.skip(f"{solver}: {reason}")


def stage_options(inst, assignment: str, variant: str) -> MilpOptions:
    """The options ``solve_stage_milp`` builds the model with (T_low and tour bounds in region mode)."""
    if assignment == "region":
        lb = lower_bound(inst)
        return MilpOptions(variant=variant, assignment=assignment, t_low=lb.t_low,
                           tour_bounds=tuple(u.tour_lower_bound for u in lb.per_uav))
    return MilpOptions(variant=variant, assignment=assignment)


def close(a: float, b: float, tol: float = TOL) -> bool:
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def check_trace(res) -> None:
    inc = [p.incumbent for p in res.trace if p.incumbent is not None]
    bnd = [p.bound for p in res.trace if p.bound is not None]
    ts = [p.t for p in res.trace]
    assert all(b <= a for a, b in zip(inc, inc[1:])), inc
    assert all(b >= a for a, b in zip(bnd, bnd[1:])), bnd
    assert ts == sorted(ts) and all(t >= 0 for t in ts)
    if res.objective is not None:
        assert res.trace and res.trace[-1].incumbent == pytest.approx(res.objective, rel=1e-9)
    if res.bound is not None and math.isfinite(res.bound):
        if any(n.startswith("the solver reported dual bound") for n in res.notes):
            # the solver's last word was below a bound it reported during the run (seen with CBC stopped
            # at its limit in the root): the trace keeps the best heard, the result the final, and a note
            assert res.bound <= res.trace[-1].bound
        else:
            assert res.trace[-1].bound == pytest.approx(res.bound, rel=1e-9)


TODAY: dict = {}


def today(inst, opts):
    """The optimum of today's HiGHS path (``formulations.solve.solve_milp``)."""
    key = (inst.name, opts.assignment, opts.variant)
    if key not in TODAY:
        run, _ = solve_milp(inst, opts, time_limit=60, threads=1)
        assert run.proven_optimal
        TODAY[key] = run.objective
    return TODAY[key]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("assignment", ["region", "joint"])
@pytest.mark.parametrize("variant", ["lower", "upper"])
def test_stage_milp_same_optimum_as_todays_highs(solver, assignment, variant):
    need(solver)
    inst = generate_instance(3, 2, 0)
    opts = stage_options(inst, assignment, variant)
    sm = build_stage_milp(inst, opts)
    res = solve_model(sm.model, solver, time_limit=60, gap=None, threads=1)
    assert res.status == "optimal" and res.proven_optimal, (res.status, res.solver_status, res.notes)
    assert close(res.objective, today(inst, opts)), (res.objective, today(inst, opts))
    assert res.bound <= res.objective * (1 + 1e-9) and close(res.bound, res.objective)
    assert res.solver == solver and res.version and res.num_cols > 0 and res.num_integers > 0
    assert res.options["rel_gap"] == 0.0 and res.options["abs_gap"] == pytest.approx(1e-9)
    check_trace(res)
    assert max_violation(sm.model) <= 1e-6  # the loaded point is the model's
    assert pyo.value(sm.model.T) == pytest.approx(res.objective, rel=1e-9)
    plan = stage_plan_from_model(sm, f"stage-milp-{variant}")
    assert plan is not None
    if variant == "upper":  # inscribed polygons: the plan keeps the exact ranges and speed
        rep = verify(inst, plan)
        assert rep.feasible, rep.violations[:3]
        assert rep.completion_time <= res.objective + 1e-6


def tiny_grid(assignment: str):
    """A tiny time-indexed model: dt = 30 s, the horizon of PMTP's plan (ranges shrunk to the inscribed polygon's,
    as ``solve_time_milp`` seeds it) on the grid."""
    inst = generate_instance(3, 2, 0) if assignment == "region" else generate_instance(2, 2, 0)
    opts = TimeMilpOptions(dt=30.0, assignment=assignment)
    if assignment == "region":
        opts = replace(opts, tour_bounds=tuple(u.tour_lower_bound for u in lower_bound(inst).per_uav))
    c = opts.shrink
    shrunk = replace(inst, r_u2u=c * inst.r_u2u - 0.1, r_u2b=c * inst.r_u2b - 0.1)
    g = grid_from_stage_plan(inst, run_method("pmtp", shrunk).stage_plan, opts.dt, opts.polygon)
    assert g is not None
    return inst, opts, g.num_steps


GRID: dict = {}


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("assignment", ["region", "joint"])
def test_time_indexed_same_optimum_across_solvers(solver, assignment):
    need(solver)
    inst, opts, N = tiny_grid(assignment)
    if assignment not in GRID:  # the reference: HiGHS on the same model (solved once)
        ref = build_time_milp(inst, opts, N)
        GRID[assignment] = (ref, solve_model(ref.model, "highs", time_limit=60, gap=None, threads=1))
    if solver == "highs":
        tm, res = GRID[assignment]
    else:
        tm = build_time_milp(inst, opts, N)
        res = solve_model(tm.model, solver, time_limit=60, gap=None, threads=1)
    assert res.proven_optimal, (res.status, res.notes)
    assert close(res.objective, GRID[assignment][1].objective)
    check_trace(res)
    g = grid_from_model(tm)
    assert g is not None and g.completion_time == pytest.approx(res.objective, abs=1e-6)
    rep = verify(inst, g.to_plan(inst, method="time-milp", assignment=assignment))
    assert rep.feasible, rep.violations[:3]


def maximisation_with_integers() -> pyo.ConcreteModel:
    """Objective sense MAX, a constant in the objective, general integers (one without an upper bound), a free
    variable, a ranged row: the MPS export's corner cases. Optimum 51.5 at x = 15, y = 0, z = -4.5, w = 7."""
    m = pyo.ConcreteModel()
    m.x = pyo.Var(domain=pyo.NonNegativeIntegers)
    m.y = pyo.Var(domain=pyo.Binary)
    m.z = pyo.Var(bounds=(-5, None))
    m.w = pyo.Var(domain=pyo.Integers, bounds=(-3, 7))
    m.f = pyo.Var()
    m.c1 = pyo.Constraint(expr=m.x + 2 * m.y + m.z <= 10.5)
    m.c2 = pyo.Constraint(expr=m.x - m.w >= -2)
    m.c3 = pyo.Constraint(expr=(1, m.z + m.w, 8))
    m.c4 = pyo.Constraint(expr=m.f == m.x + 1)
    m.o = pyo.Objective(expr=3 * m.x + m.y + m.z + m.w + 4, sense=pyo.maximize)
    return m


@pytest.mark.parametrize("solver", SOLVERS)
def test_export_corner_cases(solver):
    need(solver)
    m = maximisation_with_integers()
    res = solve_model(m, solver, time_limit=30, gap=None, threads=1)
    assert res.proven_optimal and res.objective == pytest.approx(51.5)
    assert [m.x.value, m.y.value, m.z.value, m.w.value, m.f.value] == pytest.approx([15, 0, -4.5, 7, 16], abs=1e-6)
    inc = [p.incumbent for p in res.trace if p.incumbent is not None]
    assert all(b >= a for a, b in zip(inc, inc[1:]))  # a maximisation: incumbents never decrease
    assert res.num_integers == 3


@pytest.mark.parametrize("solver", SOLVERS)
def test_mip_start_is_taken(solver):
    need(solver)
    inst = generate_instance(4, 2, 0)
    sm = build_stage_milp(inst, stage_options(inst, "region", "upper"))
    best = solve_model(sm.model, "highs", time_limit=60, gap=None, threads=1).objective  # values now loaded
    res = solve_model(sm.model, solver, time_limit=60, gap=None, threads=1, mip_start=True)
    assert res.start is not None and res.start_objective == pytest.approx(best, rel=1e-9)
    first = next(p.incumbent for p in res.trace if p.incumbent is not None)
    assert first <= best * (1 + 1e-6)  # the first incumbent is the start (or better)
    assert close(res.objective, best)


@pytest.mark.parametrize("solver", SOLVERS)
def test_time_limit_stops_with_incumbent_and_bound(solver):
    need(solver)
    inst = generate_instance(7, 3, 1)  # seconds to minutes for every solver
    sm = build_stage_milp(inst, stage_options(inst, "joint", "lower"))
    res = solve_model(sm.model, solver, time_limit=1.0, gap=None, threads=1)
    assert res.status in ("time_limit", "optimal")
    assert res.solve_s < 1.0 + 10.0  # generous: the limit is checked between nodes
    if res.status == "time_limit":
        assert not res.proven_optimal
    if res.objective is not None and res.bound is not None:
        assert res.bound <= res.objective * (1 + 1e-9)
    check_trace(res)


@pytest.mark.parametrize("solver", SOLVERS)
def test_progress_hears_the_trace_and_can_stop_the_solve(solver):
    need(solver)
    inst = generate_instance(4, 2, 0)
    opts = stage_options(inst, "region", "upper")
    heard = []
    res = solve_model(build_stage_milp(inst, opts).model, solver, time_limit=60, gap=None, threads=1,
                      progress=lambda incumbent, bound: heard.append((incumbent, bound)))
    assert heard == [(p.incumbent, p.bound) for p in res.trace]

    class Enough(Exception):
        pass

    def stop(incumbent, bound):
        if incumbent is not None:
            raise Enough

    sm = build_stage_milp(inst, opts)
    with pytest.raises(Enough):
        solve_model(sm.model, solver, time_limit=60, gap=None, threads=1, progress=stop)
    assert pyo.value(sm.model.T, exception=False) is not None  # the incumbent so far was loaded


def test_gap_option_is_the_relative_gap():
    inst = generate_instance(3, 2, 0)
    sm = build_stage_milp(inst, stage_options(inst, "region", "upper"))
    res = solve_model(sm.model, "highs", time_limit=30, gap=0.5, threads=1)
    assert res.options["rel_gap"] == 0.5 and not res.proven_optimal  # a proof needs gap 0
    assert res.objective is not None and res.bound <= res.objective


def test_bad_input():
    m = maximisation_with_integers()
    with pytest.raises(InputError, match="solver"):
        solve_model(m, "gurobi", time_limit=1, gap=None, threads=1)
    for kw in ({"time_limit": 0}, {"gap": 1.0}, {"gap": -0.1}, {"threads": 0}, {"threads": 1.5}):
        args = {"time_limit": 1, "gap": None, "threads": 1} | kw
        with pytest.raises(InputError):
            solve_model(m, "highs", **args)
    m.o2 = pyo.Objective(expr=m.x)
    with pytest.raises(InputError, match="objective"):
        solve_model(m, "highs", time_limit=1, gap=None, threads=1)


@pytest.mark.parametrize("solver,extra", [("scip", "check"), ("cbc", "cbc")])
def test_missing_package_names_the_extra(solver, extra, monkeypatch):
    import importlib

    real = importlib.import_module
    pkg = solver_class(solver).package

    def fake(name, *a, **kw):
        if name == pkg:
            raise ModuleNotFoundError(f"No module named '{pkg}'")
        return real(name, *a, **kw)

    monkeypatch.setattr(importlib, "import_module", fake)
    reason = available(solver)
    assert reason is not None and f".[{extra}]" in reason
    with pytest.raises(InputError, match=rf"\.\[{extra}\]"):
        solve_model(maximisation_with_integers(), solver, time_limit=1, gap=None, threads=1)


def test_recorder_keeps_the_running_best_and_notes_reversals():
    heard = []
    rec = Recorder(1, lambda incumbent, bound: heard.append((incumbent, bound)))
    rec.see(incumbent=float("inf"), bound=-1e20)  # "none yet" in solvers' words
    rec.see(incumbent=10.0, bound=1.0)
    rec.see(incumbent=12.0, bound=0.5)  # both worse: noted, not recorded
    rec.see(incumbent=9.0)
    rec.see(bound=float("inf"))  # proven infeasible below the incumbent: a bound of +inf is kept
    assert [(p.incumbent, p.bound) for p in rec.points] == [(10.0, 1.0), (9.0, 1.0), (9.0, math.inf)]
    assert heard == [(10.0, 1.0), (9.0, 1.0), (9.0, math.inf)]
    assert len(rec.worse) == 2 and "12.0" in rec.worse[0]
    assert np.all(np.diff([p.t for p in rec.points]) >= 0)


def test_cbc_then_debians_ipopt_in_one_process():
    # a bench worker runs tasks one after another in one process: CBC (cbcbox's Fortran runtime)
    # must not keep a later cyipopt (Debian's MUMPS) from loading. Everything runs in a fresh process:
    # this one may have loaded CBC already.
    import importlib.util
    import subprocess
    import sys

    if importlib.util.find_spec("cyipopt") is None or importlib.util.find_spec("mip") is None:
        pytest.skip("cyipopt or mip missing: install with pip install -e '.[ipopt,cbc]'")
    code = ("from formulations.mip_solvers import available; assert available('cbc') is None, available('cbc'); "
            "from formulations.mip_solvers.cbc import CbcSolver; CbcSolver(); import cyipopt; print('ok')")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-500:]
