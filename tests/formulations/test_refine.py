"""Convex refinement of stage plans (formulations/refine.py, docs/model.md section 8)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formulations.refine import RANGE_MARGIN, SPEED_EPS, refine
from formulations.refine_model import build_model
from heuristics.base import run_method
from seamless.build import build_instance
from seamless.errors import InputError
from seamless.generate import generate_instance
from seamless.instance import CP, Instance
from seamless.plan import Stage, StagePlan
from seamless.scenario import ScenarioParams, generate_scenario

R, V = 1000.0, 10.0
try:
    import cyipopt  # noqa: F401

    CYIPOPT_MISSING = ""
except ImportError as exc:  # not installed, or built against an Ipopt that is gone
    CYIPOPT_MISSING = str(exc)
needs_cyipopt = pytest.mark.skipif(
    bool(CYIPOPT_MISSING),
    reason=f"cyipopt is not importable ({CYIPOPT_MISSING}); install it with apt-get install "
    "coinor-libipopt-dev pkg-config liblapack-dev libblas-dev, then pip install cyipopt",
)
BACKENDS = ["casadi", pytest.param("cyipopt", marks=needs_cyipopt)]
GENERATED = [(4, 2, 1), (5, 3, 0), (6, 2, 7), (6, 3, 5), (7, 3, 0), (7, 3, 3), (8, 2, 2), (8, 3, 1)]


def hand(cps, num_uavs, d_safe=10.0) -> Instance:
    return Instance("hand", (0.0, 0.0), num_uavs, R, R, V, d_safe, tuple(CP(xy, h, u) for xy, h, u in cps))


def sp(*stages) -> StagePlan:
    return StagePlan(tuple(Stage(np.array(xy, dtype=float), serve, tree) for xy, serve, tree in stages), method="hand")


def kinds(result) -> set[str]:
    return {v.kind for v in result.report.violations}


@pytest.fixture(scope="module")
def pmtp_plans():
    """PMTP stage plans of small generated instances and of the paper scenario, seed 0."""
    out = []
    for K, M, seed in GENERATED:
        inst = generate_instance(K, M, seed)
        out.append((inst, run_method("pmtp", inst).stage_plan))
    inst = build_instance(generate_scenario(ScenarioParams(), 0)).instance
    out.append((inst, run_method("pmtp", inst).stage_plan))
    return out


# -- optima worked out by hand ----------------------------------------------------
@pytest.mark.parametrize("backend", BACKENDS)
def test_one_uav_two_cps(backend):
    # M = 1, CPs p0 = (300, 400) (12 s) and p1 = (800, 400) (20 s), 500 m apart, both
    # within r_u2b of the BS. Every position is fixed by a serve pair, so only the
    # flights are free: f_0 = f_1 = 500 / v, T = 12 + 20 + 2 * 500 / 10 = 132 s.
    # The input has the UAV elsewhere; refinement moves it onto the CPs.
    inst = hand([((300.0, 400.0), 12.0, 0), ((800.0, 400.0), 20.0, 0)], 1)
    plan = sp(([[0.0, 0.0]], ((0, 0),), ((0, 1),)), ([[10.0, 10.0]], ((0, 1),), ((0, 1),)))
    res = refine(inst, plan, backend=backend)
    assert res.success and res.feasible
    assert res.completion_time == pytest.approx(132.0, abs=1e-9)
    assert res.objective == pytest.approx(132.0, abs=1e-6)
    np.testing.assert_allclose(res.stage_plan.stages[0].xy, [[300.0, 400.0]])
    np.testing.assert_allclose(res.stage_plan.stages[1].xy, [[800.0, 400.0]])


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_stage_is_its_hover(backend):
    # one stage, one CP: no flight at all, T = hover
    inst = hand([((300.0, 400.0), 12.0, 0)], 1)
    res = refine(inst, sp(([[0.0, 0.0]], ((0, 0),), ((0, 1),))), backend=backend)
    assert res.success and res.feasible
    assert res.completion_time == pytest.approx(12.0, abs=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_relay_sits_at_the_lens_corner(backend):
    # r_u2b = r_u2u = R = 1000 m, v = 10 m/s, chain BS - UAV 0 - UAV 1 at both transitions.
    # Stage 0: UAV 0 collects a = (600, 800) (12 s; |a| = R), UAV 1 is free.
    # Stage 1: UAV 1 collects B = (1800, 0) (20 s), UAV 0 is free and must relay: it lies
    #   in the lens D(0, R) & D(B, R), whose corners are (900, +-sqrt(R^2 - 900^2)).
    # Both transitions fly the same two legs, so T = 32 + 2 max(|q0 - a|, |q1 - B|) / v.
    # * UAV 1 needs only |q1 - a| <= R: its best leg is |B - a| - R = 442.2 m.
    # * UAV 0: the nearest point of D(B, R) to a, on the segment a-B, is 1115.6 m from the BS,
    #   outside D(0, R); on either arc of the lens the distance to a grows away from the
    #   upper corner, so q0 = (900, 435.9) and |q0 - a| = 471.8 m: UAV 0 is the bottleneck.
    # With the model's ranges shrunk by RANGE_MARGIN the corner is at sqrt(R'^2 - 900^2).
    inst = hand([((600.0, 800.0), 12.0, 0), ((1800.0, 0.0), 20.0, 1)], 2)
    chain = ((0, 1), (1, 2))
    plan = sp(([[600.0, 800.0], [900.0, 900.0]], ((0, 0),), chain), ([[700.0, 100.0], [1800.0, 0.0]], ((1, 1),), chain))
    res = refine(inst, plan, backend=backend)
    Rm = R - RANGE_MARGIN
    corner = np.array([900.0, math.sqrt(Rm**2 - 900.0**2)])
    leg = float(np.hypot(*(corner - [600.0, 800.0])))
    assert res.success and res.feasible
    np.testing.assert_allclose(res.stage_plan.stages[1].xy[0], corner, atol=1e-5)
    assert res.completion_time == pytest.approx(32.0 + 2 * leg / V, abs=1e-6)
    assert res.completion_time == pytest.approx(126.355958, abs=1e-4)  # the corner of the unshrunk lens
    q1 = res.stage_plan.stages[0].xy[1]
    assert np.linalg.norm(q1 - [600.0, 800.0]) <= R and np.linalg.norm(q1 - [1800.0, 0.0]) <= leg + 1e-6
    assert res.input_completion_time == pytest.approx(plan.completion_time(inst))
    assert res.completion_time < res.input_completion_time


@pytest.mark.parametrize("backend", BACKENDS)
def test_d_safe_broken_is_reported_and_kept_on_request(backend):
    # d_safe = 200 m; a = (500, 0) (UAV 0, 12 s), b = (600, 0) (UAV 1, 20 s), 100 m apart.
    # Unconstrained, each free UAV waits where the other stage needs it (UAV 1 at b in
    # stage 0, UAV 0 at a in stage 1): nothing flies, T = 32 s (+ 2 eps / v), and the UAVs
    # are 100 m apart at stage 0: the verifier reports the separation.
    # keep_d_safe linearises around the input (UAV 1 at (900, 0) in stage 0, UAV 0 at
    # (300, 0) in stage 1): q1.x >= 700 + delta, q0.x <= 400 - delta, so each leg is at least
    # 100 + delta, flown in parallel 200 + delta apart: T = 32 + 2 (100 + delta) / v.
    inst = hand([((500.0, 0.0), 12.0, 0), ((600.0, 0.0), 20.0, 1)], 2, d_safe=200.0)
    chain = ((0, 1), (1, 2))
    plan = sp(([[500.0, 0.0], [900.0, 0.0]], ((0, 0),), chain), ([[300.0, 0.0], [600.0, 0.0]], ((1, 1),), chain))
    free = refine(inst, plan, backend=backend)
    assert free.success and not free.feasible and kinds(free) == {"separation"}
    assert free.completion_time == pytest.approx(32.0, abs=1e-5)
    kept = refine(inst, plan, backend=backend, keep_d_safe=True)
    assert kept.success and kept.feasible
    assert kept.completion_time == pytest.approx(32.0 + 2 * (100.0 + RANGE_MARGIN) / V, abs=1e-5)
    np.testing.assert_allclose(kept.stage_plan.stages[0].xy[1], [700.0 + RANGE_MARGIN, 0.0], atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_infeasible_structure_is_reported(backend):
    # UAV 0 relays for UAVs 1 and 2, which collect 2121 m apart: no point is within r_u2u
    # of both, so the fixed tree cannot be kept. The solver says so, and so does the verifier.
    inst = hand([((1500.0, 0.0), 12.0, 1), ((0.0, 1500.0), 20.0, 2)], 3)
    plan = sp(([[500.0, 500.0], [1500.0, 0.0], [0.0, 1500.0]], ((1, 0), (2, 1)), ((0, 1), (1, 2), (1, 3))))
    res = refine(inst, plan, backend=backend)
    assert not res.success and res.status == "Infeasible_Problem_Detected"
    assert not res.feasible and "backhaul" in kinds(res)


# -- PMTP plans ----------------------------------------------------------------------
def test_refinement_never_worse_and_verified(pmtp_plans):
    for inst, plan in pmtp_plans:
        res = refine(inst, plan)
        assert res.success, (inst.name, res.status)
        # the input is feasible for the model up to its margins (RANGE_MARGIN, SPEED_EPS)
        slack = len(plan.stages) * (RANGE_MARGIN + SPEED_EPS) / inst.v_max + 1e-9 * res.input_completion_time
        assert res.input_completion_time == pytest.approx(plan.completion_time(inst))
        assert res.completion_time <= res.input_completion_time + slack, inst.name
        # the model restricts the exact cone by at most SPEED_EPS per flight
        assert res.completion_time <= res.objective + 1e-6
        assert res.objective <= res.completion_time + len(plan.stages) * SPEED_EPS / inst.v_max + 1e-6
        # the one judge: feasible, or the result says what broke (only d_safe can)
        assert res.feasible or kinds(res) <= {"separation"}, (inst.name, res.report.summary())
        assert res.feasible, (inst.name, res.report.summary())  # so far every PMTP plan refines feasibly
        for a, b in zip(plan.stages, res.stage_plan.stages):
            assert a.serve == b.serve and a.tree == b.tree
        assert res.stage_plan.method == f"{plan.method}+refine"
        assert res.stage_plan.assignment == plan.assignment


def test_refinement_improves_the_paper_scenario(pmtp_plans):
    inst, plan = pmtp_plans[-1]
    res = refine(inst, plan)
    assert res.feasible and res.improvement > 1e-3  # 1268.23 s -> 1265.27 s at seed 0


@needs_cyipopt
def test_backends_agree(pmtp_plans):
    for inst, plan in pmtp_plans:
        a = refine(inst, plan, backend="casadi")
        b = refine(inst, plan, backend="cyipopt")
        assert a.success and b.success, (inst.name, a.status, b.status)
        assert b.objective == pytest.approx(a.objective, rel=1e-6), inst.name
        assert b.completion_time == pytest.approx(a.completion_time, rel=1e-6), inst.name
        assert "Ipopt 3.11" in b.solver_version or "Ipopt" in b.solver_version
        assert b.feasible


@pytest.mark.parametrize("backend", BACKENDS)
def test_any_start_reaches_the_same_optimum(pmtp_plans, backend):
    # convex: moving every free position anywhere (out of range, too) changes nothing
    rng = np.random.default_rng(0)
    for inst, plan in pmtp_plans[1:5]:
        base = refine(inst, plan, backend=backend)
        moved = StagePlan(
            tuple(Stage(st.xy + rng.uniform(-500, 500, st.xy.shape), st.serve, st.tree) for st in plan.stages),
            method=plan.method, assignment=plan.assignment,
        )
        again = refine(inst, moved, backend=backend)
        assert again.success
        assert again.objective == pytest.approx(base.objective, rel=1e-7), inst.name


def test_result_fields(pmtp_plans):
    inst, plan = pmtp_plans[0]
    res = refine(inst, plan)
    assert res.backend == "casadi" and "casadi" in res.solver_version and "Ipopt" in res.solver_version
    assert res.status == "Solve_Succeeded" and res.iterations > 0 and res.wall_s > 0
    assert res.completion_time == pytest.approx(res.stage_plan.completion_time(inst))
    assert res.stage_plan.extra["refine"]["backend"] == "casadi"
    no_report = refine(inst, plan, verify_plan=False)
    assert no_report.report is None and not no_report.feasible


# -- bad input ------------------------------------------------------------------------
def _bad_cases():
    inst = hand([((600.0, 800.0), 12.0, 0), ((1800.0, 0.0), 20.0, 1)], 2)
    chain = ((0, 1), (1, 2))
    good0 = ([[600.0, 800.0], [900.0, 900.0]], ((0, 0),), chain)
    good1 = ([[700.0, 100.0], [1800.0, 0.0]], ((1, 1),), chain)
    yield "no stages", inst, StagePlan(()), {}, "stages"
    yield "no tree", inst, sp(good0, (good1[0], good1[1], ())), {}, "stages[1].tree"
    yield "all trees missing", inst, sp((good0[0], good0[1], ()), (good1[0], good1[1], ())), {}, "stages[0].tree"
    yield "tree does not span", inst, sp((good0[0], good0[1], ((0, 1), (0, 1))), good1), {}, "stages[0].tree"
    yield "tree with a self-loop", inst, sp(good0, (good1[0], good1[1], ((0, 1), (2, 2)))), {}, "stages[1].tree"
    yield "tree names no such node", inst, sp((good0[0], good0[1], ((0, 1), (1, 3))), good1), {}, "stages[0].tree"
    yield "wrong number of positions", inst, sp(([[600.0, 800.0]], ((0, 0),), chain), good1), {}, "stages[0].xy"
    yield "no such CP", inst, sp((good0[0], ((0, 5),), chain), good1), {}, "stages[0].serve"
    yield "no such UAV", inst, sp((good0[0], ((4, 0),), chain), good1), {}, "stages[0].serve"
    # the BS edge of UAV 1 while it collects B, 1800 m out: two fixed ends, out of range
    star = ((0, 1), (0, 2))
    yield "fixed edge out of range", inst, sp(good0, (good1[0], good1[1], star)), {}, "stages[1].tree"
    yield "unknown backend", inst, sp(good0, good1), {"backend": "gurobi"}, "backend"
    yield "bad tol", inst, sp(good0, good1), {"tol": 0.0}, "tol"
    yield "bad max_iter", inst, sp(good0, good1), {"max_iter": 0}, "max_iter"
    same = ([[600.0, 800.0], [600.0, 800.0]], ((0, 0),), chain)
    yield "coincident UAVs with keep_d_safe", inst, sp(same, good1), {"keep_d_safe": True}, "stages[0].xy"


@pytest.mark.parametrize("case", list(_bad_cases()), ids=lambda c: c[0])
def test_bad_input(case):
    _, inst, plan, options, field = case
    with pytest.raises(InputError) as err:
        refine(inst, plan, **options)
    assert err.value.field == field


def test_a_timed_plan_is_not_a_stage_plan(pmtp_plans):
    inst, plan = pmtp_plans[0]
    with pytest.raises(InputError) as err:
        refine(inst, plan.to_plan(inst))
    assert err.value.field == "stage_plan"


def test_model_sizes():
    # 2 stages x 2 UAVs: 4 speed rows; chain edges at both stages, minus the BS edge of
    # UAV 0 at stage 0 (both ends fixed, in range): 3 range rows
    inst = hand([((600.0, 800.0), 12.0, 0), ((1800.0, 0.0), 20.0, 1)], 2)
    chain = ((0, 1), (1, 2))
    plan = sp(([[600.0, 800.0], [900.0, 900.0]], ((0, 0),), chain), ([[700.0, 100.0], [1800.0, 0.0]], ((1, 1),), chain))
    model = build_model(inst, plan)
    assert len(model.speed) == 4 and len(model.ranges) == 3 and len(model.linear) == 0
    assert model.num_vars == 2 * 2 * 2 + 2
    fixed = model.lb == model.ub
    assert fixed.sum() == 4  # two served positions


def test_hand_coded_derivatives_match_finite_differences(pmtp_plans):
    # the cyipopt backend's Jacobian and Lagrangian Hessian, against central differences
    from formulations.refine_backends import _HandCodedRows

    inst, plan = pmtp_plans[3]
    model = build_model(inst, plan, keep_d_safe=True)
    rows = _HandCodedRows(model)
    rng = np.random.default_rng(1)
    x = model.x0 + rng.normal(0, 0.05, model.num_vars)
    x[2 * model.num_points :] = rng.uniform(0.2, 1.0, model.num_stages)  # f > 0: the rows' domain
    lam = rng.uniform(0.1, 1.0, rows.m)
    h = 1e-6

    def dense(vals, pattern, shape):
        out = np.zeros(shape)
        np.add.at(out, pattern, vals)
        return out

    J = dense(rows.jacobian(x), rows.jacobianstructure(), (rows.m, model.num_vars))
    H = dense(rows.hessian(x, lam, 1.0), rows.hessianstructure(), (model.num_vars,) * 2)
    E = np.eye(model.num_vars) * h
    J_fd = np.column_stack([(rows.constraints(x + e) - rows.constraints(x - e)) / (2 * h) for e in E])
    grad_l = lambda y: lam @ dense(rows.jacobian(y), rows.jacobianstructure(), (rows.m, model.num_vars))  # noqa: E731
    H_fd = np.column_stack([(grad_l(x + e) - grad_l(x - e)) / (2 * h) for e in E])
    np.testing.assert_allclose(J, J_fd, atol=1e-6)
    np.testing.assert_allclose(H, np.tril(H_fd), atol=1e-5)
    assert np.all(np.triu(H, 1) == 0)  # Ipopt wants the lower triangle only
    assert len(model.linear) > 0 and len(model.ranges) > 0 and len(model.speed) > 0
