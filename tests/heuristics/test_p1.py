"""The P1 planner (heuristics/p1.py): every plan passes the verifier, never worse than its start,
deterministic, the hand-checked optima, bad input. Small iteration budgets keep the file fast."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from heuristics.base import run_method
from heuristics.p1 import P1Options, plan_p1
from heuristics.p1_place import decode, place_stage, relays_needed, stage_rows
from heuristics.p1_steps import from_stage_plan, join_steps, reoptimise, retime, to_plan
from heuristics.pmtp import plan_pmtp
from seamless.errors import InputError
from seamless.method import Progress, get_method
from seamless.generate import generate_instance
from seamless.instance import CP, Instance
from seamless.regions import reach, region_index
from seamless.verify import verify

R = 1000.0


def hand(cps, num_uavs, r=R, v=10.0, d_safe=30.0) -> Instance:
    return Instance("hand", (0.0, 0.0), num_uavs, r, r, v, d_safe, tuple(CP(xy, h, u) for xy, h, u in cps))


def run(inst: Instance, assignment: str = "joint", iterations: int = 4, seed: int = 0):
    """Plan, and check what every plan must satisfy."""
    plan, info = plan_p1(inst, assignment=assignment, iterations=iterations, time_limit=600.0, seed=seed)
    rep = verify(inst, plan)
    assert rep.feasible, rep.summary()
    assert plan.method == "p1" and plan.assignment == assignment
    assert plan.completion_time == pytest.approx(rep.completion_time)
    assert plan.completion_time <= info["first_plan"]["completion_time"] + 1e-6  # never worse than its start
    assert info["completion_time"] == pytest.approx(plan.completion_time)
    json.dumps(info)
    return plan, info


# -- every plan passes the verifier ------------------------------------------------------
@st.composite
def instances(draw):
    """K 1-8, M 1-3, CPs near the reach of the rings (a fifth of them anywhere), hovers 0-30 s."""
    M = draw(st.integers(1, 3))
    K = draw(st.integers(1, 8))
    r_u2b = draw(st.sampled_from([800.0, 1000.0]))
    r_u2u = draw(st.sampled_from([700.0, 1000.0]))
    outer = reach(M, r_u2b, r_u2u)
    cps = []
    for _ in range(K):
        far = draw(st.booleans()) or draw(st.booleans())
        frac = draw(st.floats(0.85, 1.0) if far else st.floats(0.05, 1.0))
        ang = draw(st.floats(0.0, math.pi / 2))
        h = draw(st.sampled_from([0.0, 3.0, 12.5, 30.0]))
        d = frac * outer
        cps.append(CP((d * math.cos(ang), d * math.sin(ang)), h, min(region_index(d, r_u2b, r_u2u), M - 1)))
    return Instance("hyp", (0.0, 0.0), M, r_u2u, r_u2b, 10.0, 30.0, tuple(cps))


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances(), st.sampled_from(["joint", "region"]), st.integers(0, 3))
def test_every_plan_passes_the_verifier(inst, assignment, seed):
    run(inst, assignment, iterations=3, seed=seed)


# -- edge cases ------------------------------------------------------------------------------
def test_one_uav():
    # a square of side 600 m at 10 m/s: the tour is 240 s, plus 4 x 5 s of hover (= T_low, the optimum)
    inst = hand([((100, 100), 5, 0), ((700, 100), 5, 0), ((700, 700), 5, 0), ((100, 700), 5, 0)], 1)
    for a in ("joint", "region"):
        plan, _ = run(inst, a)
        assert plan.completion_time == pytest.approx(260.0, abs=1e-3)


def test_one_cp_beyond_r_u2b_needs_a_relay():
    # 1500 m out with ranges of 1000 m: UAV 0 must relay; the collector just hovers there
    inst = hand([((1500.0, 0.0), 12.0, 1)], 2)
    for a in ("joint", "region"):
        plan, _ = run(inst, a)
        assert plan.completion_time == pytest.approx(12.0, abs=1e-3)


def test_a_cp_that_needs_no_collection():
    # an instance has at least one CP (seamless.instance); one with nothing to collect at the BS takes no time
    plan, info = run(hand([((0.0, 0.0), 0.0, 0)], 2), iterations=2)
    assert plan.completion_time == pytest.approx(0.0)


def test_every_cp_in_one_region():
    inst = hand([((1300.0, 200.0), 10.0, 1), ((1500.0, 600.0), 20.0, 1), ((1200.0, 900.0), 5.0, 1),
                 ((1700.0, 300.0), 8.0, 1)], 3)
    for a in ("joint", "region"):
        plan, info = run(inst, a, iterations=6)
        if a == "region":
            assert {c.uav for c in plan.collect} == {1}


def test_cps_beyond_r_u2b_need_two_relays():
    inst = hand([((2600.0, 300.0), 10.0, 2), ((2500.0, 900.0), 10.0, 2), ((400.0, 300.0), 10.0, 0)], 3)
    for a in ("joint", "region"):
        run(inst, a, iterations=6)


def test_two_cps_closer_than_d_safe():
    # 10 m apart with d_safe = 30 m: no two UAVs may collect them at once
    inst = hand([((500.0, 0.0), 20.0, 0), ((510.0, 0.0), 20.0, 0), ((1500.0, 0.0), 20.0, 1)], 2)
    for a in ("joint", "region"):
        plan, _ = run(inst, a, iterations=8)
        both = [c for c in plan.collect if c.cp in (0, 1)]
        for c in both:
            for d in both:
                if c.uav != d.uav:
                    assert c.end <= d.start + 1e-6 or d.end <= c.start + 1e-6


def test_zero_hover_cps():
    inst = hand([((500.0, 0.0), 0.0, 0), ((1500.0, 0.0), 0.0, 1), ((600.0, 400.0), 7.0, 0)], 2)
    run(inst, "joint", iterations=4)


# -- never worse than its start; deterministic ---------------------------------------------------
def test_never_worse_than_pmtp_and_first_plan_is_pmtp():
    inst = generate_instance(6, 3, 1)
    sp, _ = plan_pmtp(inst)
    t_pmtp = sp.completion_time(inst)
    for a in ("joint", "region"):
        plan, info = run(inst, a, iterations=5)
        assert info["first_plan"]["completion_time"] == pytest.approx(t_pmtp)
        assert info["pmtp"] == pytest.approx(t_pmtp)
        assert plan.completion_time <= t_pmtp + 1e-6
        assert info["improvements"] == len(info["history"]) - 1
        if a == "joint":
            assert info["iterations"] == 5 and info["stopped"] == "iterations"
        else:  # region mode stops at T_low, a proven bound on every region plan (792.97 s here)
            assert info["stopped"] == "optimal: T_low reached" and info["iterations"] <= 5
            assert plan.completion_time == pytest.approx(info["t_low"], rel=1e-6)


def test_same_plan_for_the_same_seed_and_budget():
    inst = generate_instance(5, 3, 0)
    for a in ("joint", "region"):
        p1, i1 = plan_p1(inst, assignment=a, iterations=6, seed=3, time_limit=600.0)
        p2, i2 = plan_p1(inst, assignment=a, iterations=6, seed=3, time_limit=600.0)
        assert p1.completion_time == p2.completion_time
        assert p1.collect == p2.collect
        for a_, b_ in zip(p1.uavs, p2.uavs):
            assert np.array_equal(a_.t, b_.t) and np.array_equal(a_.xy, b_.xy)
        assert i1["history"][-1]["completion_time"] == i2["history"][-1]["completion_time"]


def test_free_association_and_asynchrony_beat_the_proven_region_optimum_of_p2():
    # gen-k6-m3-s1: the stage MILP proves 815.74 s optimal for P2 in region mode (results/bench/gaps);
    # asynchrony alone reaches T_low = 792.97 s (so the P1-region optimum), the free association more
    inst = generate_instance(6, 3, 1)
    reg, _ = run(inst, "region", iterations=10)
    joi, info = run(inst, "joint", iterations=10)
    assert reg.completion_time == pytest.approx(792.9714, abs=1e-2)
    assert joi.completion_time < 750.0 and info["start"].startswith("sectors")


# -- region mode reaches the hand-checked P1-region optima (= T_low) -----------------------------
def test_region_one_cp_by_hand():
    inst = hand([((300.0, 0.0), 25.0, 0)], 1, r=2000.0, v=30.0)
    plan, _ = run(inst, "region")
    assert plan.completion_time == pytest.approx(25.0, abs=1e-3)


def test_region_one_uav_two_cps_by_hand():
    # 540 m apart at 30 m/s, 10 s of hover each: 10 + 18 + 10 + 18 = 56 s
    inst = hand([((300.0, 0.0), 10.0, 0), ((300.0, 540.0), 10.0, 0)], 1, r=2000.0, v=30.0)
    plan, _ = run(inst, "region")
    assert plan.completion_time == pytest.approx(56.0, abs=1e-3)


def test_region_p1_beats_p2_by_hand():
    # UAV 0 relays from A (600, 0) and collects A for 40 s; UAV 1 tours B1 (1500, 0) and B2 (1500, 360),
    # 10 s each, at 10 m/s with ranges of 1000 m. UAV 0 collects while UAV 1 flies: 10 + 36 + 10 + 36 = 92 s
    # (= T_low); PMTP's synchronised stages take 122 s.
    inst = hand([((600.0, 0.0), 40.0, 0), ((1500.0, 0.0), 10.0, 1), ((1500.0, 360.0), 10.0, 1)], 2)
    plan, info = run(inst, "region", iterations=10)
    assert info["pmtp"] == pytest.approx(122.0, abs=1e-3)
    assert plan.completion_time == pytest.approx(92.0, abs=1e-3)


# -- the building blocks ----------------------------------------------------------------------------
def test_step_plan_of_a_stage_plan_keeps_its_time_and_reoptimising_never_loses():
    inst = generate_instance(6, 3, 0)
    sp, _ = plan_pmtp(inst)
    steps = from_stage_plan(inst, sp)
    assert retime(inst, steps).sum() == pytest.approx(sp.completion_time(inst))
    res = reoptimise(inst, steps)
    assert res.steps is not None
    assert res.durations.sum() <= sp.completion_time(inst) + 1e-6
    assert verify(inst, to_plan(inst, res.steps, res.durations)).feasible


def test_decode_and_a_window_solve():
    inst = generate_instance(6, 3, 0)
    sp, _ = plan_pmtp(inst)
    structure = tuple(tuple(sorted(s.serve)) for s in sp.stages if s.serve)
    dec = decode(inst, structure)
    assert dec is not None and not dec.fixed.any() and np.isnan(dec.fixed_durations).all()
    full = reoptimise(inst, dec.steps)
    assert full.steps is not None


def test_collectors_join_in_arrival_order_and_leave_by_hover():
    # three collectors; UAV 2 arrives first, then 0, then 1; hovers 10, 30, 20 s
    inst = hand([((500.0, 0.0), 10.0, 0), ((0.0, 500.0), 30.0, 0), ((400.0, 400.0), 20.0, 0)], 3)
    stage = ((0, 0), (1, 1), (2, 2))
    together = stage_rows(inst, stage, None)  # all start together: released by hover, shortest first
    assert [r.tolist() for r in together] == [[0, 1, 2], [-1, 1, 2], [-1, 1, -1]]
    rows = stage_rows(inst, stage, {0: 3.0, 1: 8.0, 2: -4.0})
    assert [r.tolist() for r in rows] == [[-1, -1, 2], [0, -1, 2], [0, 1, 2], [-1, 1, 2], [-1, 1, -1]]
    # the common start is contained: the joining steps may shrink to nothing
    assert [r.tolist() for r in rows[-len(together):]] == [r.tolist() for r in together]
    assert join_steps(np.array(rows)).tolist() == [True, True, False, False, False]
    assert stage_rows(inst, ((0, 0),), {0: 5.0})[0].tolist() == [0, -1, -1]


def test_a_staggered_decode_is_never_slower_than_a_common_start():
    inst = generate_instance(8, 3, 0)
    sp, _ = plan_pmtp(inst)
    structure = tuple(tuple(sorted(s.serve)) for s in sp.stages if s.serve)
    both = []
    for stagger in (False, True):
        res = reoptimise(inst, decode(inst, structure, stagger=stagger).steps)
        assert res.steps is not None
        assert verify(inst, to_plan(inst, res.steps, res.durations)).feasible
        both.append(res.durations.sum())
    assert both[1] <= both[0] + 1e-3


def test_relays_by_the_exact_geometry():
    inst = hand([((2500.0, 0.0), 5.0, 2)], 3)
    assert relays_needed(inst, 900.0, True) == 0
    assert relays_needed(inst, 1500.0, True) == 1
    assert relays_needed(inst, 2500.0, True) == 2
    got = place_stage(inst, {2: np.array([2500.0, 0.0])}, {0: np.zeros(2), 1: np.zeros(2)})
    assert got is not None
    xy, tree = got
    nodes = np.vstack([[0.0, 0.0], xy])
    assert len(tree) == 3
    for i, j in tree:
        assert np.linalg.norm(nodes[i] - nodes[j]) <= R + 1e-6
    assert min(np.linalg.norm(xy[a] - xy[b]) for a in range(3) for b in range(a + 1, 3)) >= inst.d_safe
    assert place_stage(inst, {1: np.array([1900.0, 0.0]), 2: np.array([0.0, 2900.0])},
                       {0: np.zeros(2)}) is None  # one relay cannot link both


# -- interface ---------------------------------------------------------------------------------------
def test_run_method_verifies_and_reports():
    inst = generate_instance(4, 2, 0)
    seen = []

    class Heard(Progress):
        def emit(self) -> None:
            if self.note != "p1: verified plan":  # the method's own last word, after the search
                seen.append((self.trace[-1][1], self.note))

    res = get_method("p1").run(inst, P1Options(time_limit=60.0, iterations=3), Heard())
    assert res.report.feasible and res.plan.method == "p1"
    for key in ("first_plan", "improvements", "iterations", "start", "wall_s"):
        assert key in res.info
    assert set(res.info["first_plan"]) >= {"completion_time", "wall_s"}
    assert seen and seen[0][1] == "pmtp" and seen[-1][0] == pytest.approx(res.times.completion_time)
    assert len(seen) == res.info["improvements"] + 1


def test_time_limit_stops_the_search():
    inst = generate_instance(8, 3, 0)
    plan, info = plan_p1(inst, time_limit=0.01)
    assert verify(inst, plan).feasible and info["iterations"] == 0


@pytest.mark.parametrize("kw, field", [
    ({"time_limit": -1.0}, "time_limit"),
    ({"time_limit": 0.0}, "time_limit"),
    ({"time_limit": float("nan")}, "time_limit"),
    ({"iterations": -1}, "iterations"),
    ({"iterations": 2.5}, "iterations"),
    ({"assignment": "owner"}, "assignment"),
    ({"seed": -3}, "seed"),
])
def test_bad_input_names_the_field(kw, field):
    with pytest.raises(InputError) as exc:
        plan_p1(generate_instance(2, 1, 0), **kw)
    assert exc.value.field == field
