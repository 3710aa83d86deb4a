"""PMTP (Algorithm 2): every plan passes the verifier; edge cases; the bound holds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heuristics.base import run_method
from heuristics.bound import lower_bound
from heuristics.geometry import Annulus, least_detour_point, paper_p3_point
from seamless.build import build_instance
from seamless.generate import generate_instance
from seamless.instance import CP, Instance
from seamless.scenario import ScenarioParams, generate_scenario

R = 1000.0


def hand(cps, num_uavs, d_safe=30.0) -> Instance:
    return Instance("hand", (0.0, 0.0), num_uavs, R, R, 10.0, d_safe,
                    tuple(CP(xy, h, u) for xy, h, u in cps))


def check(inst: Instance):
    res = run_method("pmtp", inst)
    assert res.report.feasible
    lb = lower_bound(inst)
    assert lb.certified and lb.t_low <= res.times.completion_time + 1e-6
    assert res.stage_plan is not None
    assert res.stage_plan.completion_time(inst) == pytest.approx(res.times.completion_time)
    served = sorted(k for st_ in res.stage_plan.stages for _, k in st_.serve)
    assert served == list(range(inst.num_cps))
    return res


@pytest.fixture(scope="module")
def paper_instances():
    return [build_instance(generate_scenario(ScenarioParams(), seed)).instance for seed in (0, 3)]


def test_paper_scenarios(paper_instances):
    for inst in paper_instances:
        res = check(inst)
        assert res.info["num_stages"] >= max(len(inst.cps_of(m)) for m in range(inst.num_uavs))


def test_one_uav_is_its_tsp_tour():
    # a unit-free square of side 600 m: the tour is 2400 m, 240 s at 10 m/s, plus 4 x 5 s of hover
    inst = hand([((100, 100), 5, 0), ((700, 100), 5, 0), ((700, 700), 5, 0), ((100, 700), 5, 0)], 1)
    res = check(inst)
    assert res.times.completion_time == pytest.approx(240 + 20)


def test_one_cp():
    res = check(hand([((1500, 0), 12.0, 1)], 2))
    assert res.times.completion_time == pytest.approx(12.0)


def test_every_cp_in_region_one():
    check(hand([((300, 100), 5, 0), ((600, 500), 8, 0), ((100, 900), 3, 0)], 2))


def test_empty_middle_region():
    inst = hand([((500, 0), 5, 0), ((0, 600), 5, 0), ((2500, 300), 9, 2), ((2300, 1100), 4, 2)], 3)
    res = check(inst)
    assert inst.cps_of(1) == []
    assert res.report.margins.u2u is not None


def test_two_cps_closer_than_d_safe():
    # CP 0 (UAV 0) and CP 1 (UAV 1) are 10 m apart, either side of the ring at 1000 m
    inst = hand([((995, 0), 5, 0), ((1005, 0), 5, 1), ((0, 1500), 5, 1)], 2)
    res = check(inst)
    assert res.report.margins.d_safe >= -1e-3


def test_simultaneous_collection_beats_one_at_a_time():
    # UAV 0's CP lies in range of UAV 1's: they collect together (one stage), so
    # T is below the sum of hovers plus flights of a one-at-a-time plan
    inst = hand([((800, 0), 20, 0), ((1600, 0), 30, 1)], 2)
    res = check(inst)
    assert res.times.completion_time == pytest.approx(30.0)
    assert res.info["matched"] == {"0": 1}


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 9), st.integers(1, 3), st.integers(0, 10_000))
def test_generated_instances(k, m, seed):
    check(generate_instance(k, m, seed))


def test_p3_exact_against_the_paper_closed_form():
    # edge from (0, 0) to (2000, 0); CP at (1000, 1500): the circle of radius 1000 about it
    # is crossed by no point of the edge, so the best waypoint is (1000, 500), straight below
    a, b, p = np.array([0.0, 0.0]), np.array([2000.0, 0.0]), np.array([1000.0, 1500.0])
    q, detour = least_detour_point(a, b, [Annulus(tuple(p), 30.0, 1000.0)])
    assert q == pytest.approx([1000.0, 500.0], abs=1e-4)
    assert detour == pytest.approx(2 * np.hypot(1000, 500) - 2000)
    # read relative to p, the closed form points the same way here and agrees
    assert paper_p3_point(p, a, b, 1000.0) == pytest.approx([1000.0, 500.0])
    # but where the edge crosses the disk, the exact detour is zero while the
    # closed form still lands on the circle
    p2 = np.array([1000.0, 400.0])
    q2, d2 = least_detour_point(a, b, [Annulus(tuple(p2), 30.0, 1000.0)])
    assert d2 == 0.0 and abs(q2[1]) < 1e-9
    q_paper = paper_p3_point(p2, a, b, 1000.0)
    assert np.hypot(*(q_paper - p2)) == pytest.approx(1000.0)
    assert np.hypot(*(a - q_paper)) + np.hypot(*(q_paper - b)) - 2000 > 100


def test_pmtp_is_no_worse_than_cstp_on_the_paper_scenario(paper_instances):
    for inst in paper_instances:
        assert run_method("pmtp", inst).times.completion_time <= run_method("cstp", inst).times.completion_time
