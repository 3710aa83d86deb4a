"""The stage MILP of P2 and its certified sandwich, on tiny instances (CI)."""

from __future__ import annotations

import pytest

from formulations.milp_solve import solve_milp
from formulations.results import OPTIMAL_GAP
from formulations.solve import solve_stage_milp
from formulations.stage_milp import MilpOptions, build_stage_milp
from heuristics.base import run_method
from heuristics.bound import lower_bound
from seamless.errors import InputError
from seamless.generate import generate_instance
from seamless.instance import CP, Instance
from seamless.verify import verify

TINY = [(3, 1, 0), (4, 2, 0), (5, 2, 1), (4, 2, 7), (5, 2, 3)]


def hand(cps, num_uavs, r=1000.0, v=10.0) -> Instance:
    return Instance("hand", (0.0, 0.0), num_uavs, r, r, v, 30.0, tuple(CP(xy, h, u) for xy, h, u in cps))


def test_one_uav_two_cps_by_hand():
    # one UAV, CPs 600 m apart: T = 5 + 7 + 2 * 600 / 10 = 132 s, whatever the polygon
    inst = hand([((200, 0), 5.0, 0), ((200, 600), 7.0, 0)], 1)
    res = solve_stage_milp(inst, time_limit=30, refine=False, heuristics=())
    assert res.status == "optimal"
    assert res.lower_bound == pytest.approx(132.0, rel=1e-9)
    assert res.upper_bound == pytest.approx(132.0, rel=1e-9)


def test_simultaneous_collection_by_hand():
    # UAV 0 collects at (800, 0) while UAV 1 collects at (1600, 0), 800 m apart: one stage, T = max(20, 30)
    inst = hand([((800, 0), 20.0, 0), ((1600, 0), 30.0, 1)], 2)
    res = solve_stage_milp(inst, time_limit=30, refine=False, heuristics=())
    assert res.status == "optimal" and res.upper_bound == pytest.approx(30.0)
    assert len(res.plan.stages) == 1


def test_lower_variant_relaxes_and_upper_restricts():
    inst = generate_instance(4, 2, 0)
    lo, _ = solve_milp(inst, MilpOptions(variant="lower", cuts=False), time_limit=30)
    up, _ = solve_milp(inst, MilpOptions(variant="upper", cuts=False), time_limit=30)
    assert lo.proven_optimal and up.proven_optimal
    assert lo.objective <= up.objective + 1e-6
    # the upper variant's plan keeps every range and the speed with exact norms
    assert verify(inst, up.stage_plan).feasible
    assert up.stage_plan.completion_time(inst) <= up.objective + 1e-6


@pytest.mark.parametrize("k, m, seed", TINY)
def test_certified_sandwich_on_tiny_instances(k, m, seed):
    inst = generate_instance(k, m, seed)
    res = solve_stage_milp(inst, time_limit=30, refine=False)
    lb = lower_bound(inst)
    assert all(r.proven_optimal for r in res.runs)
    assert res.lower_bound <= res.upper_bound + 1e-6
    assert res.lower_bound >= lb.t_low - 1e-9  # region mode: at least T_low
    assert verify(inst, res.plan).feasible
    # tangent cuts close the polygon's error (up to 1 - cos(pi/32) = 0.48 % without them): proven optimal
    assert res.status == "optimal" and res.gap <= OPTIMAL_GAP
    # no heuristic plan that fits the model beats the upper bound
    for c in res.candidates:
        if c.counted:
            assert res.upper_bound <= c.completion_time + 1e-9
    for name in ("pmtp", "cstp"):
        assert res.upper_bound <= run_method(name, inst).times.completion_time + 1e-6


def test_joint_mode_is_no_worse_than_region_mode():
    inst = generate_instance(4, 2, 0)
    region = solve_stage_milp(inst, time_limit=30, refine=False)
    joint = solve_stage_milp(inst, assignment="joint", time_limit=30, refine=False)
    assert joint.lower_bound <= region.upper_bound + 1e-6
    assert joint.upper_bound <= region.upper_bound + 1e-6
    assert joint.plan.assignment == "joint" and verify(inst, joint.plan).feasible


def test_eq_24_mode_serves_in_every_stage():
    inst = generate_instance(4, 2, 7)
    res = solve_stage_milp(inst, time_limit=30, refine=False, motion_only=False, heuristics=())
    assert all(st.serve for st in res.plan.stages)
    free = solve_stage_milp(inst, time_limit=30, refine=False, heuristics=())
    assert free.lower_bound <= res.lower_bound + 1e-6  # allowing more can only help


def test_time_limit_returns_incumbent_and_bound():
    inst = generate_instance(8, 3, 1)
    res = solve_stage_milp(inst, time_limit=1.0, refine=False)
    assert res.upper_bound is not None and res.lower_bound is not None  # PMTP at least, and T_low
    lower_run = res.runs[0]
    assert lower_run.status in ("time_limit", "optimal")
    assert lower_run.bound is not None


def test_single_and_multi_commodity_agree():
    inst = generate_instance(4, 2, 3)
    a = solve_stage_milp(inst, time_limit=30, refine=False, flow="single", heuristics=())
    b = solve_stage_milp(inst, time_limit=30, refine=False, flow="multi", heuristics=())
    assert a.runs[0].objective == pytest.approx(b.runs[0].objective, rel=1e-6)


def test_bad_options():
    inst = generate_instance(3, 1, 0)
    with pytest.raises(InputError, match="polygon = 2"):
        build_stage_milp(inst, MilpOptions(polygon=2))
    with pytest.raises(InputError, match="time_limit = -1"):
        solve_stage_milp(inst, time_limit=-1)
    with pytest.raises(InputError, match="flow = 'triple'"):
        MilpOptions(flow="triple")


def test_tangent_cuts_close_the_polygon_gap():
    inst = generate_instance(4, 2, 1)
    plain = solve_stage_milp(inst, time_limit=30, refine=True, oa_rounds=0)
    oa = solve_stage_milp(inst, time_limit=30, refine=True)
    assert plain.gap > 1e-3  # the J-gon alone leaves 0.16 % here
    assert oa.lower_bound >= plain.lower_bound - 1e-9
    assert oa.status == "optimal" and oa.upper_bound == pytest.approx(plain.upper_bound, rel=1e-9)


def test_refinement_never_loses():
    inst = generate_instance(5, 2, 3)
    raw = solve_stage_milp(inst, time_limit=30, refine=False)
    ref = solve_stage_milp(inst, time_limit=30, refine=True)
    assert ref.upper_bound <= raw.upper_bound + 1e-9


@pytest.mark.parametrize("flow", ["single", "multi"])
def test_pmtp_warm_start_is_taken(flow):
    from formulations.solve import solve_stage_milp
    from seamless.generate import generate_instance

    res = solve_stage_milp(generate_instance(5, 2, 1), time_limit=20, flow=flow, refine=False)
    assert any("warm-started from pmtp" in n for n in res.notes), res.notes
