"""Tests of TTP (heuristics/ttp.py): every plan through the one verifier."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from seamless.errors import InputError
from heuristics.base import PlanningError, run_method
from heuristics.ttp import plan_ttp, relay_fractions
from seamless.build import build_instance
from seamless.instance import CP, Instance
from seamless.regions import region_index
from seamless.scenario import ScenarioParams, generate_scenario
from seamless.verify import verify

PAPER_SEEDS = (0, 1, 2)


def make_instance(cps, num_uavs, r_u2b=1000.0, r_u2u=1000.0, v_max=10.0, d_safe=30.0, bs=(0.0, 0.0),
                  name="test") -> Instance:
    """An instance from ``[((x, y), hover), ...]``; owners by the region division."""
    return Instance(
        name=name,
        bs=bs,
        num_uavs=num_uavs,
        r_u2u=r_u2u,
        r_u2b=r_u2b,
        v_max=v_max,
        d_safe=d_safe,
        cps=tuple(
            CP(xy=(float(x), float(y)), hover=float(h),
               uav=region_index(math.hypot(x - bs[0], y - bs[1]), r_u2b, r_u2u))
            for (x, y), h in cps
        ),
    )


# The edge cases, shared with test_cstp.py. Ranges 1000 m unless stated.
EDGE_CASES = {
    "one-uav": dict(cps=[((100, 200), 5), ((500, -300), 3), ((-700, 100), 2)], num_uavs=1),
    "one-cp-one-uav": dict(cps=[((300, 400), 7)], num_uavs=1),
    "one-cp-three-uavs": dict(cps=[((2500, 0), 7)], num_uavs=3),
    "one-cp-zero-hover": dict(cps=[((300, 400), 0)], num_uavs=2),
    # every CP in region 1 (UAV 0's disk), one of them 22 m from the BS
    "all-in-region-1": dict(cps=[((100, 50), 4), ((20, 10), 3), ((600, 200), 2), ((-300, -400), 1)], num_uavs=2),
    "all-in-region-1-unequal-ranges": dict(
        cps=[((100, 50), 4), ((20, 10), 3), ((600, 200), 2), ((-300, -400), 1)], num_uavs=2, r_u2u=700.0),
    # CPs in regions 1 and 3 of a 3-UAV instance, none in region 2
    "empty-middle-region": dict(cps=[((500, 100), 4), ((2500, 300), 3), ((2200, -900), 2), ((300, -600), 1)],
                                num_uavs=3),
    # two CPs 10 m apart (< d_safe = 30 m), across the region boundary, then within one region
    "close-pair-across-regions": dict(cps=[((995, 0), 4), ((1005, 0), 3), ((1500, 500), 2)], num_uavs=2),
    "close-pair-one-region": dict(cps=[((1500, 0), 4), ((1510, 0), 3), ((500, 500), 2)], num_uavs=2),
    # BS amid the CPs: the tour passes through the near-BS disk
    "bs-amid-cps": dict(cps=[((50, 0), 4), ((-50, 0), 3), ((0, 60), 2), ((0, -40), 1), ((800, 0), 2)],
                        num_uavs=3),
    "straight-through-bs": dict(cps=[((2500, 0), 5), ((-2500, 1), 5)], num_uavs=3, d_safe=60.0),
    "all-near-bs": dict(cps=[((20, 0), 4), ((-20, 0), 3), ((0, 20), 2)], num_uavs=2),
    # r_u2b != r_u2u and a CP near the reach: even spacing would break a hop
    "unequal-ranges-near-reach": dict(cps=[((1900, 0), 4), ((1200, 800), 3), ((300, 0), 2)], num_uavs=3,
                                      r_u2u=500.0),
    "cp-at-reach": dict(cps=[((3000, 0), 4), ((0, 3000), 3), ((2121.3203435596424, 2121.3203435596424), 2)],
                        num_uavs=3),
}


@pytest.fixture(scope="module")
def paper():
    """The paper scenario's instances, built once per module."""
    return {s: build_instance(generate_scenario(ScenarioParams(), s)).instance for s in PAPER_SEEDS}


def relay_chain_ok(instance, plan, times, collector):
    """Relays on the BS-collector segment, in chain order, at the given times."""
    bs = np.asarray(instance.bs)
    p = plan.uavs[collector].position(times) - bs
    relays = [m for m in range(instance.num_uavs) if m != collector]
    f, _ = relay_fractions(instance, "auto")
    for r, m in enumerate(relays):
        q = plan.uavs[m].position(times) - bs
        assert np.allclose(q, f[r] * p, atol=1e-6)


# -- the paper scenario --------------------------------------------------------
@pytest.mark.parametrize("seed", PAPER_SEEDS)
def test_paper_scenario_feasible(paper, seed):
    inst = paper[seed]
    res = run_method("ttp", inst)  # raises unless the verifier accepts the plan
    assert res.report.feasible and not res.report.violations
    assert res.plan.assignment == "joint"
    assert res.plan.method == "ttp"
    assert res.stage_plan is None
    # one UAV (the outermost) collects everything
    assert {c.uav for c in res.plan.collect} == {inst.num_uavs - 1}
    assert sorted(c.cp for c in res.plan.collect) == list(range(inst.num_cps))
    assert res.report.margins.d_safe > 0 and res.report.margins.u2u > 0 and res.report.margins.u2b > 0
    # nothing slows it: T = tour / v_max + hover, the tour being an exact TSP tour
    info = res.info
    assert info["tour_proven_optimal"]
    assert info["wait_s"] == 0.0 and info["near_bs_passages"] == 0
    assert res.plan.completion_time == pytest.approx(info["tour_length"] / inst.v_max + inst.hover.sum(), abs=1e-6)
    # the relays are on the segment BS - collector at every instant
    relay_chain_ok(inst, res.plan, np.linspace(0, res.plan.completion_time, 997), inst.num_uavs - 1)


def test_paper_scenario_starts_at_first_cp(paper):
    inst = paper[0]
    plan, info = plan_ttp(inst)
    first = info["tour"][0]
    assert np.allclose(plan.uavs[-1].xy[0], inst.cps[first].xy)
    assert plan.collect[0].cp == first and plan.collect[0].start == 0.0
    plan2, info2 = plan_ttp(inst, start=5)
    assert info2["tour"][0] == 5
    assert plan2.completion_time == pytest.approx(plan.completion_time, abs=1e-6)
    assert verify(inst, plan2).feasible


# -- edge cases ------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(EDGE_CASES))
def test_edge_cases_feasible(name):
    inst = make_instance(**EDGE_CASES[name], name=name)
    res = run_method("ttp", inst)
    assert res.report.feasible
    info = res.info
    T = info["tour_length"] / inst.v_max + inst.hover.sum() + info["wait_s"]
    assert res.plan.completion_time == pytest.approx(T, abs=1e-6)
    if inst.d_safe > 0 and inst.num_uavs > 1:
        # the near-BS rule keeps every pair at least cos(30 deg) * 1.5 d_safe apart
        assert res.report.margins.d_safe >= (1.5 * math.cos(math.pi / 6) - 1) * inst.d_safe - 1e-6


def test_near_bs_passage_is_handled():
    inst = make_instance(**EDGE_CASES["all-in-region-1"])
    plan, info = plan_ttp(inst)
    assert info["near_bs_passages"] == 1
    assert info["near_bs_radius"] == pytest.approx(1.5 * 30 / 0.5)
    assert verify(inst, plan).feasible
    # a pass straight through the BS with no CP inside: the turn is a wait at the exit
    inst = make_instance(**EDGE_CASES["straight-through-bs"])
    plan, info = plan_ttp(inst)
    assert info["near_bs_passages"] == 2 and info["wait_s"] > 0
    assert verify(inst, plan).feasible


def test_single_cp_is_a_hover():
    inst = make_instance(**EDGE_CASES["one-cp-three-uavs"])
    plan, info = plan_ttp(inst)
    assert plan.completion_time == pytest.approx(7.0)
    assert info["tour_length"] == 0.0
    for tr in plan.uavs:
        assert np.allclose(tr.xy, tr.xy[0])
    relay_chain_ok(inst, plan, np.array([0.0, 3.5, 7.0]), 2)


# -- spacing -------------------------------------------------------------------------
def test_spacing_even_and_ranges():
    inst = make_instance([((1900, 0), 1)], 3, r_u2b=1000.0, r_u2u=500.0)
    # even spacing: hops of 1900/3 = 633 m > r_u2u = 500 m
    with pytest.raises(PlanningError, match="even spacing"):
        plan_ttp(inst, spacing="even")
    f, used = relay_fractions(inst, "auto")
    assert used == "ranges"
    assert np.allclose(f, [1000 / 2000, 1500 / 2000])
    res = run_method("ttp", inst)
    assert res.info["spacing"] == "ranges"
    # equal ranges: the two spacings coincide, and auto says "even"
    inst = make_instance([((2500, 0), 1)], 3)
    f_even, used = relay_fractions(inst, "auto")
    f_rng, _ = relay_fractions(inst, "ranges")
    assert used == "even" and np.allclose(f_even, f_rng) and np.allclose(f_even, [1 / 3, 2 / 3])
    with pytest.raises(InputError, match="spacing"):  # a bad option, refused before planning
        plan_ttp(inst, spacing="odd")


def test_other_collector():
    inst = make_instance(**EDGE_CASES["empty-middle-region"])
    res = run_method("ttp", inst, collector=0)
    assert {c.uav for c in res.plan.collect} == {0}
    with pytest.raises(PlanningError):
        plan_ttp(inst, collector=3)


def test_d_safe_too_large_is_an_error():
    inst = make_instance([((500, 0), 1)], 4, r_u2b=300.0, r_u2u=300.0, d_safe=60.0)
    with pytest.raises(PlanningError, match="near-BS radius"):
        plan_ttp(inst)


# -- a tiny instance worked out by hand ------------------------------------------------
def tiny_instance() -> Instance:
    """Two UAVs, both ranges 1000 m, v_max 10 m/s, d_safe 10 m.

    A = (500, 0), hover 10 s, in the disk of UAV 0 (the paper's region 1);
    B = (1400, 0), hover 20 s, in the ring of UAV 1 (region 2);
    C = (1200, 500), hover 5 s, in the ring of UAV 1, |C| = 1300 m.
    """
    return make_instance([((500, 0), 10), ((1400, 0), 20), ((1200, 500), 5)], 2, d_safe=10.0)


def test_tiny_instance_by_hand():
    # TTP: UAV 1 flies the triangle A-B-C, the only tour of three CPs:
    # |AB| = 900, |BC| = sqrt(200^2 + 500^2) = 538.516, |CA| = sqrt(700^2 + 500^2) = 860.233,
    # 2298.749 m at 10 m/s = 229.875 s, plus 10 + 20 + 5 = 35 s of hover: T = 264.875 s.
    # The relay (UAV 0) flies at half the collector's distance from the BS (ranges equal: even
    # spacing, f = 1/2); hops of at most |B|/2 = 700 m, so r_u2b could shrink by 300 m; the
    # near-BS radius 1.5*10/0.5 = 30 m is never entered.
    inst = tiny_instance()
    res = run_method("ttp", inst)
    by_hand = (900 + math.sqrt(200**2 + 500**2) + math.sqrt(700**2 + 500**2)) / 10 + 35
    assert by_hand == pytest.approx(264.875, abs=1e-3)
    assert res.plan.completion_time == pytest.approx(by_hand, abs=1e-9)
    assert res.info["fractions"] == [0.5]
    assert res.report.margins.u2b == pytest.approx(1000 - 700, abs=2e-3)
    relay_chain_ok(inst, res.plan, np.linspace(0, by_hand, 101), 1)


# -- random instances ---------------------------------------------------------------------
@st.composite
def random_instances(draw):
    M = draw(st.integers(1, 4))
    r_u2b = draw(st.floats(500, 1500))
    r_u2u = draw(st.floats(500, 1500))
    reach = (r_u2b + (M - 1) * r_u2u) * (1 - 1e-9)
    K = draw(st.integers(1, 9))
    cps = []
    for _ in range(K):
        r = draw(st.one_of(st.floats(0, 150), st.floats(0, reach)))
        a = draw(st.floats(0, 2 * math.pi))
        cps.append(((r * math.cos(a), r * math.sin(a)), draw(st.floats(0, 30))))
    return make_instance(cps, M, r_u2b=r_u2b, r_u2u=r_u2u, v_max=draw(st.floats(5, 30)),
                         d_safe=draw(st.sampled_from([0.0, 30.0, 60.0])))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_instances())
def test_random_instances_feasible(inst):
    try:
        res = run_method("ttp", inst)
    except PlanningError as exc:  # only the documented refusal: d_safe too large for the ranges
        assert "near-BS radius" in str(exc)
        return
    assert res.report.feasible
