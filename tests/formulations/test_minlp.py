"""The stage model of P2 as a convex MINLP with exact norms (Bonmin B-BB), on tiny instances (CI)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from formulations.minlp import solve_minlp  # noqa: E402
from formulations.minlp_model import build_minlp, range_big_m  # noqa: E402
from formulations.solve import solve_stage_milp  # noqa: E402
from heuristics.base import run_method  # noqa: E402
from seamless.errors import InputError  # noqa: E402
from seamless.generate import generate_instance  # noqa: E402
from seamless.instance import CP, Instance  # noqa: E402
from seamless.verify import verify  # noqa: E402

# (K, M, seed): fast for B-BB (a few seconds at most); (3, 2, 3) and (4, 2, 1) are instances where
# the backhaul binds, so the MILP's certified interval is not closed by T_low alone
TINY = [(3, 1, 0), (4, 1, 2), (3, 2, 0), (4, 2, 0), (3, 2, 3), (4, 2, 1)]


def hand(cps, num_uavs, r=1000.0, v=10.0) -> Instance:
    return Instance("hand", (0.0, 0.0), num_uavs, r, r, v, 30.0, tuple(CP(xy, h, u) for xy, h, u in cps))


def test_one_uav_two_cps_by_hand():
    # one UAV, CPs 600 m apart, both in range of the BS: T = 5 + 7 + 2 * 600 / 10 = 132 s
    inst = hand([((200, 0), 5.0, 0), ((200, 600), 7.0, 0)], 1)
    res = solve_minlp(inst, time_limit=30)
    assert res.status == "optimal"
    assert res.upper_bound == pytest.approx(132.0, rel=1e-9)
    assert 132.0 - 1e-3 <= res.lower_bound <= 132.0
    assert res.runs[0].variant == "minlp" and res.runs[0].proven_optimal


def test_relay_must_move_by_hand():
    # r_u2b = r_u2u = 1000 m, v = 10 m/s. UAV 1 owns A = (1800, 0) and B = (0, 1800) (both beyond r_u2b);
    # UAV 0 owns nothing and relays. No point is within 1000 m of both A and B (|AB| = 2546 m > 2000 m),
    # so the relay must move between the two stages; it needs only |(900, 0) - (0, 900)| = 1273 m, less
    # than UAV 1's 2546 m, so UAV 1's tour sets the time: T = 10 + 10 + 2 * 1800 sqrt(2) / 10 = 529.117 s,
    # which is also T_low (eq. 28): the optimum.
    inst = hand([((1800, 0), 10.0, 1), ((0, 1800), 10.0, 1)], 2)
    T = 20.0 + 2 * 1800 * math.sqrt(2) / 10
    res = solve_minlp(inst, time_limit=30)
    assert res.status == "optimal"
    assert res.upper_bound == pytest.approx(T, rel=1e-7)
    assert T - 1e-3 <= res.lower_bound <= res.upper_bound
    relay = np.array([st.xy[0] for st in res.plan.stages])
    assert np.ptp(relay, axis=0).max() > 100.0  # the relay moved
    assert verify(inst, res.plan).feasible


def test_simultaneous_collection_by_hand():
    # UAV 0 at (800, 0) and UAV 1 at (1600, 0), 800 m apart, collect at once: one stage, T = max(20, 30)
    inst = hand([((800, 0), 20.0, 0), ((1600, 0), 30.0, 1)], 2)
    res = solve_minlp(inst, time_limit=30)
    assert res.status == "optimal" and res.upper_bound == pytest.approx(30.0, rel=1e-9)
    assert len(res.plan.stages) == 1


@pytest.mark.parametrize("k, m, seed", TINY)
def test_minlp_optimum_lies_in_the_milp_interval(k, m, seed):
    # the MILP's lower bound is a relaxation of the exact stage model and its upper bound a feasible plan
    # of it, so the exact optimum must lie between them (the MINLP's value is a verified plan's exact T)
    inst = generate_instance(k, m, seed)
    milp = solve_stage_milp(inst, time_limit=60)
    res = solve_minlp(inst, time_limit=60)
    assert res.status == "optimal", res.notes
    T = res.upper_bound
    assert milp.lower_bound - 1e-6 * T <= T <= milp.upper_bound + 1e-6 * T
    # the MINLP's own proven bound is a lower bound too: it cannot exceed a verified plan of the model
    assert res.lower_bound <= milp.upper_bound + 1e-6 * T
    assert res.lower_bound <= T
    # its plan passes the verifier, and its candidates say what became of them
    assert verify(inst, res.plan).feasible
    assert any(c.source == "minlp" and c.counted for c in res.candidates)


def test_time_limited_run_returns_a_status():
    inst = generate_instance(5, 2, 3)  # B-BB needs about a minute here
    res = solve_minlp(inst, time_limit=0.5)
    assert res.status in ("feasible", "optimal")  # PMTP's verified plan is a candidate: never no_plan
    assert res.runs[0].status in ("LIMIT_EXCEEDED", "SUCCESS")
    if res.status != "optimal":
        assert res.runs[0].bound is None  # Bonmin's unproven bound is never used ...
        assert res.lower_bound == res.t_low  # ... but T_low, certified for region plans, is
    assert res.plan is not None and verify(inst, res.plan).feasible
    assert res.wall_s < 60


def test_solver_failure_is_a_status_not_an_exception():
    inst = hand([((200, 0), 5.0, 0)], 1)
    res = solve_minlp(inst, solver_options={"no_such_bonmin_option": 1})
    assert res.runs[0].status in ("exception", "crashed") and res.runs[0].bound is None
    assert res.runs[0].objective is None and res.plan_source == "pmtp"  # what is known still stands
    assert any("no_such_bonmin_option" in n for n in res.notes)
    alone = solve_minlp(inst, solver_options={"no_such_bonmin_option": 1}, heuristics=(), assignment="joint")
    assert alone.status == "error" and alone.upper_bound is None and alone.lower_bound is None


def test_warm_start_is_used_and_never_beaten_by_much():
    inst = generate_instance(4, 2, 0)
    pmtp = run_method("pmtp", inst).stage_plan
    res = solve_minlp(inst, time_limit=60, warm_start=pmtp)
    assert any("warm-started" in n for n in res.notes)
    assert res.upper_bound <= pmtp.completion_time(inst) + 1e-9
    assert res.options["warm_start"] == "pmtp"


def test_joint_and_eq_24_modes():
    inst = generate_instance(3, 2, 0)
    region = solve_minlp(inst, time_limit=60)
    joint = solve_minlp(inst, assignment="joint", time_limit=60)
    assert joint.plan.assignment == "joint" and verify(inst, joint.plan).feasible
    assert joint.upper_bound <= region.upper_bound + 1e-6 * region.upper_bound  # more freedom, no worse
    strict = solve_minlp(inst, motion_only=False, time_limit=60)
    assert all(st.serve for st in strict.plan.stages)
    assert strict.upper_bound >= region.lower_bound - 1e-6 * region.upper_bound


def test_ignored_options_are_noted():
    inst = hand([((200, 0), 5.0, 0)], 1)
    res = solve_minlp(inst, threads=2, polygon=8, d_safe=True)
    assert res.status == "optimal" and res.upper_bound == pytest.approx(5.0)
    assert any("threads ignored" in n for n in res.notes)
    assert any("d_safe not modelled" in n for n in res.notes)


def test_range_big_m_is_the_largest_squared_distance_in_the_box():
    inst = generate_instance(4, 2, 0)
    mm = build_minlp(inst)
    lo, hi = mm.box
    r = inst.r_u2u / mm.length
    assert range_big_m(mm, 1, 2) == pytest.approx(float(((hi - lo) ** 2).sum()) - r * r)
    corners = [np.array([x, y]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]
    far = max(float(c @ c) for c in corners)  # the BS is the origin of the scaled box
    assert range_big_m(mm, 0, 1) == pytest.approx(far - (inst.r_u2b / mm.length) ** 2)
    assert sum(mm.discrete) == mm.num_binaries > 0


def test_bad_options():
    inst = hand([((200, 0), 5.0, 0)], 1)
    with pytest.raises(InputError, match="time_limit"):
        solve_minlp(inst, time_limit=-1)
    with pytest.raises(InputError, match="assignment"):
        solve_minlp(inst, assignment="shared")
    with pytest.raises(InputError, match="gap"):
        solve_minlp(inst, gap=1.5)
