"""The time-indexed MILP of P1 (formulations/time_milp.py) on tiny instances (CI).

Every solve uses one thread and a time limit; the whole file is meant to run in
well under a minute.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from formulations.solve import solve_stage_milp
from formulations.time_grid import SPEED_MARGIN, GridPlan, grid_from_stage_plan, hover_steps, retime, separation_breaks, subdivide
from formulations.time_milp import TimeMilpOptions
from formulations.time_solve import solve_time_milp
from seamless.cli import main
from seamless.errors import InputError
from seamless.generate import generate_instance
from seamless.instance import CP, Instance, save_instance
from seamless.verify import verify

C32 = math.cos(math.pi / 32)


def hand(cps, num_uavs, r=2000.0, v=30.0) -> Instance:
    return Instance("hand", (0.0, 0.0), num_uavs, r, r, v, 30.0, tuple(CP(xy, h, u) for xy, h, u in cps))


def solve(inst, dt, **kw):
    kw.setdefault("time_limit", 30)
    kw.setdefault("threads", 1)
    return solve_time_milp(inst, dt=dt, **kw)


def test_one_cp_by_hand():
    # one UAV, one CP with 25 s of hover, dt = 10: ceil(25 / 10) = 3 steps standing at the CP, so the grid
    # optimum is 30 s; re-timed with exact hovers it is 25 s, which is P1's optimum (= T_low, so "optimal")
    inst = hand([((300.0, 0.0), 25.0, 0)], 1)
    res = solve(inst, 10)
    assert res.runs[0].proven_optimal
    assert res.grid_completion_time == pytest.approx(30.0)
    assert res.refined_completion_time == pytest.approx(25.0, abs=1e-6)
    assert res.lower_bound == pytest.approx(25.0) and res.status == "optimal"
    assert verify(inst, res.plan).feasible and verify(inst, res.milp_plan).feasible


def test_one_uav_two_cps_by_hand():
    # CPs 540 m apart, 10 s of hover each, v = 30 m/s, dt = 10 s: a step is at most 300 cos(pi/32) = 298.6 m, so
    # each way takes 2 steps (540 <= 597.2) and never 1; with one hover step per CP the grid optimum is 6 steps
    # = 60 s. P1's optimum is 10 + 18 + 10 + 18 = 56 s (= T_low); the refinement reaches it up to Ipopt's tolerance.
    inst = hand([((300.0, 0.0), 10.0, 0), ((300.0, 540.0), 10.0, 0)], 1)
    res = solve(inst, 10)
    assert res.runs[0].proven_optimal and res.runs[0].objective == pytest.approx(60.0)
    assert res.grid_completion_time == pytest.approx(60.0)
    assert 56.0 - 1e-6 <= res.refined_completion_time <= 56.0 + 1e-3
    assert res.lower_bound == pytest.approx(56.0)
    assert verify(inst, res.plan).feasible


def test_p1_beats_p2_by_hand():
    # UAV 0 relays from A (600, 0) and collects A for 40 s; UAV 1 tours B1 (1500, 0) and B2 (1500, 360), 10 s each,
    # v = 10 m/s, ranges 1000 m. P1: UAV 0 collects while UAV 1 flies: T = 10 + 36 + 10 + 36 = 92 s (= T_low).
    # P2: A's 40 s stage holds UAV 1 too, and the other B's stage adds 10 s: T = 72 + 40 + 10 = 122 s.
    # Grid, dt = 10: a step is at most 100 cos(pi/32) = 99.5 m, 360 m takes 4 steps: 1 + 4 + 1 + 4 = 10 steps.
    inst = hand([((600.0, 0.0), 40.0, 0), ((1500.0, 0.0), 10.0, 1), ((1500.0, 360.0), 10.0, 1)], 2, r=1000.0, v=10.0)
    res = solve(inst, 10)
    assert res.runs[0].proven_optimal and res.grid_completion_time == pytest.approx(100.0)
    assert 92.0 - 1e-6 <= res.refined_completion_time <= 100.0
    assert res.upper_bound <= res.refined_completion_time
    assert verify(inst, res.plan).feasible
    p2 = solve_stage_milp(inst, time_limit=30, threads=1, heuristics=(), refine=False)
    assert p2.status == "optimal" and p2.upper_bound == pytest.approx(122.0, rel=1e-6)
    assert res.upper_bound < p2.upper_bound - 20


@pytest.mark.parametrize("k,m,seed", [(3, 1, 0), (2, 2, 3), (4, 2, 1)])
def test_plans_pass_the_verifier(k, m, seed):
    inst = generate_instance(k, m, seed)
    res = solve(inst, 20)
    assert res.status in ("optimal", "feasible") and res.plan is not None
    assert verify(inst, res.plan).feasible and verify(inst, res.milp_plan).feasible
    assert res.lower_bound == pytest.approx(res.t_low)  # region mode: T_low, the one P1 lower bound known
    assert res.lower_bound <= res.upper_bound + 1e-6
    assert res.refined_completion_time <= res.grid_completion_time + 1e-6
    counted = {c.source for c in res.candidates if c.counted}
    assert {"time-milp", "time-milp+retime"} <= counted
    out = res.to_dict()
    assert {"status", "lower_bound", "upper_bound", "gap", "wall_s", "options"} <= set(out)
    assert out["options"]["formulation"] == "time-milp" and out["options"]["dt"] == 20
    json.dumps(out, default=str)


def test_joint_mode_and_no_lower_bound():
    inst = generate_instance(2, 2, 3)
    res = solve(inst, 20, assignment="joint")
    assert res.lower_bound is None and res.gap is None and res.status == "feasible"
    assert res.plan.assignment == "joint" and verify(inst, res.plan).feasible


def test_finest_dt_no_worse_than_p2_beyond_rounding():
    # Tolerance, argued: let Q be the stage MILP's upper-variant plan (inscribed ranges, as the grid's) with S
    # stages and time T_Q. grid_from_stage_plan(Q) rounds each of the S hovers up to whole steps and cuts each
    # flight f_s into ceil(f_s / (c' dt)) steps, c' = c (1 - SPEED_MARGIN) (the speed rows' margin), so
    # it lasts at most T_Q / c' + 2 S dt; where it fits the grid's rows it is a grid plan, the grid optimum is
    # no longer, and refinement only shortens it:
    #     refined <= grid <= T_Q / c' + 2 S dt,   c = cos(pi / 32).
    # Here the finest dt is 10 s (dt = 5 s takes minutes on this instance). The P2 optimum T* <= T_Q, and
    # T_Q = T* on this instance; the test checks refined <= T* + (T_Q / c' - T_Q + 2 S dt).
    inst = generate_instance(4, 2, 1)
    dt = 10.0
    p2 = solve_stage_milp(inst, time_limit=30, threads=1, refine=False, heuristics=("pmtp",), oa_rounds=1)
    Q = next(r for r in p2.runs if r.variant == "upper").stage_plan
    T_Q, S = Q.completion_time(inst), len(Q.stages)
    c_eff = C32 * (1 - SPEED_MARGIN)
    tol = T_Q / c_eff - T_Q + 2 * S * dt
    res = solve(inst, dt)
    assert res.grid_completion_time <= T_Q + tol + 1e-6
    assert res.refined_completion_time <= p2.upper_bound + tol + 1e-6
    g = grid_from_stage_plan(inst, Q, dt)
    if g is not None:
        assert g.completion_time <= T_Q / c_eff + 2 * S * dt + 1e-6
        if res.runs[0].proven_optimal:
            assert res.grid_completion_time <= g.completion_time + 1e-6
    # on this instance P1 actually beats P2, even its certified lower bound (observed 199.6-205.6 s against
    # [212.3, 212.7] s; a regression guard): UAVs fly while others collect
    assert res.refined_completion_time < p2.lower_bound


def test_subdivided_coarse_grid_seeds_a_finer_one():
    inst = hand([((300.0, 0.0), 10.0, 0), ((300.0, 540.0), 10.0, 0)], 1)
    coarse = solve(inst, 20)
    fine = solve(inst, 10, warm_grid=coarse.grid)
    assert fine.grid_completion_time <= coarse.grid_completion_time + 1e-9
    g = subdivide(coarse.grid, 10.0)
    assert g.num_steps == 2 * coarse.grid.num_steps and verify(inst, g.to_plan(inst)).feasible
    assert subdivide(coarse.grid, 7.0) is None


def test_time_limit_returns_incumbent():
    inst = generate_instance(4, 2, 1)
    res = solve(inst, 10, time_limit=0.05)
    assert res.runs[0].objective is not None  # the warm start at least
    assert res.upper_bound is not None and res.status in ("feasible", "optimal")
    assert verify(inst, res.plan).feasible


def test_hover_steps_rounding():
    inst = hand([((300.0, 0.0), 20.0, 0), ((300.0, 10.0), 20.000000001, 0), ((0.0, 300.0), 0.0, 0)], 1)
    assert hover_steps(inst, 10.0).tolist() == [2, 2, 0]  # exact multiples are not inflated by a float error
    assert hover_steps(inst, 7.0).tolist() == [3, 3, 0]


def test_retime_keeps_geometry_and_hover():
    inst = hand([((300.0, 0.0), 15.0, 0)], 1)
    q = np.array([[[300.0, 0.0]], [[300.0, 0.0]], [[300.0, 0.0]], [[0.0, 0.0]], [[300.0, 0.0]]])
    g = GridPlan(q=q, collect=np.array([[0], [0], [-1], [-1]]), trees=(((0, 1),),) * 4, dt=10.0, source="hand")
    d = retime(inst, g)
    assert d[:2].sum() == pytest.approx(15.0, abs=1e-6) and d[2:] == pytest.approx([10.0, 10.0])
    assert verify(inst, g.to_plan(inst, d)).feasible


def test_separation_check_along_a_step():
    inst = hand([((300.0, 0.0), 5.0, 0), ((0.0, 300.0), 5.0, 1)], 2)
    # two UAVs swap places through the same point: 0 m apart at mid-step, far apart at both knots
    q = np.array([[[100.0, 0.0], [-100.0, 0.0]], [[-100.0, 0.0], [100.0, 0.0]]])
    g = GridPlan(q=q, collect=np.array([[-1, -1]]), trees=None, dt=10.0, source="hand")
    assert separation_breaks(inst, g) == {(0, 1, 0)}


def test_d_safe_rows_keep_plans_verified():
    inst = hand([((600.0, 0.0), 40.0, 0), ((1500.0, 0.0), 10.0, 1), ((1500.0, 360.0), 10.0, 1)], 2, r=1000.0, v=10.0)
    res = solve(inst, 20, d_safe=True)
    assert verify(inst, res.plan).feasible and verify(inst, res.milp_plan).feasible
    assert res.options["d_safe"] is True


@pytest.mark.parametrize("kw,field", [
    ({"dt": 0}, "dt"), ({"dt": -5.0}, "dt"), ({"dt": float("nan")}, "dt"), ({"dt": "10"}, "dt"),
    ({"dt": 10, "polygon": 2}, "polygon"), ({"dt": 10, "horizon": 0}, "horizon"),
    ({"dt": 10, "time_limit": 0}, "time_limit"), ({"dt": 10, "threads": 0}, "threads"),
    ({"dt": 10, "gap": 1.5}, "gap"), ({"dt": 10, "assignment": "both"}, "assignment"),
])
def test_bad_input_names_the_field(kw, field):
    with pytest.raises(InputError) as exc:
        solve_time_milp(generate_instance(2, 1, 0), **kw)
    assert exc.value.field == field


def test_options_check_dt():
    with pytest.raises(InputError, match="dt"):
        TimeMilpOptions(dt=0.0)


def test_cli_time_milp(tmp_path, capsys):
    inst = tmp_path / "inst.json"
    save_instance(generate_instance(3, 1, 0), inst)
    assert main(["solve", str(inst), "--formulation", "time-milp", "--dt", "20", "--time-limit", "20",
                 "--threads", "1", "--out", str(tmp_path / "p1.json"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"status", "lower_bound", "upper_bound", "gap", "wall_s", "options", "dt", "horizon"} <= set(res)
    assert res["options"]["formulation"] == "time-milp" and res["upper_bound"] is not None
    assert main(["verify", str(inst), str(tmp_path / "p1.json")]) == 0
    capsys.readouterr()
    assert main(["solve", str(inst), "--formulation", "time-milp"]) == 2  # no --dt
    assert "dt" in capsys.readouterr().err


def test_no_grid_plan_is_reported_not_raised():
    # a CP at the very reach of the rings: every seed needs the full range, which the inscribed 3-gon cuts
    inst = hand([((1990.0, 0.0), 10.0, 0)], 1, r=2000.0)
    res = solve_time_milp(inst, dt=10, polygon=3, time_limit=5, threads=1)
    assert res.status == "no_plan" and res.plan is None and res.upper_bound is None
    assert any("horizon" in n for n in res.notes)
