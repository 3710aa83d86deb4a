"""Tests of CSTP (heuristics/cstp.py): every plan through the one verifier."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from seamless.errors import InputError
from heuristics.base import PlanningError, chain_tree, run_method
from heuristics.cstp import _bad_pairs, _Placer, _via, cstp_sequence, plan_cstp
from seamless.build import build_instance
from seamless.scenario import ScenarioParams, generate_scenario
from seamless.verify import verify
from tests.heuristics.test_ttp import EDGE_CASES, make_instance, random_instances, tiny_instance

PAPER_SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def paper():
    """The paper scenario's instances, built once per module."""
    return {s: build_instance(generate_scenario(ScenarioParams(), s)).instance for s in PAPER_SEEDS}


def angles(inst):
    d = inst.cp_xy - np.asarray(inst.bs)
    return np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * math.pi), np.hypot(d[:, 0], d[:, 1])


def check_structure(inst, res):
    """One stage per CP (plus motion-only stages), served by its owner, chain tree everywhere."""
    sp = res.stage_plan
    assert sp is not None and sp.assignment == "region" and sp.method == "cstp"
    served = [st.serve for st in sp.stages if st.serve]
    assert len(served) == inst.num_cps
    assert [k for ((_, k),) in served] == res.info["sequence"]
    for ((m, k),) in served:
        assert m == inst.cps[k].uav
    for st in sp.stages:
        assert st.tree == chain_tree(inst.num_uavs)
    # every declared tree is in range at both ends of its transition
    assert not res.report.notes
    assert len(sp.stages) == inst.num_cps + res.info["via_stages"]


# -- the paper scenario ----------------------------------------------------------
@pytest.mark.parametrize("seed", PAPER_SEEDS)
def test_paper_scenario_feasible(paper, seed):
    inst = paper[seed]
    res = run_method("cstp", inst)  # raises unless the verifier accepts the plan
    assert res.report.feasible and not res.report.violations
    check_structure(inst, res)
    assert res.info["via_stages"] == 0 and res.info["relaxed"] == 0
    m = res.report.margins
    assert m.u2b > 0 and m.u2u > 0 and m.d_safe > 0
    # one CP at a time: the hover time is the sum of the hovers
    assert res.times.hover_time == pytest.approx(inst.hover.sum(), abs=1e-6)
    assert res.plan.completion_time == pytest.approx(res.stage_plan.completion_time(inst), abs=1e-9)


def test_paper_scenario_idle_uavs_in_their_regions(paper):
    inst = paper[0]
    sp, info = plan_cstp(inst)
    assert info["relaxed"] == 0
    R = [inst.r_u2b + j * inst.r_u2u for j in range(inst.num_uavs)]
    bs = np.asarray(inst.bs)
    for st in sp.stages:
        (m, _), = st.serve
        for j in range(inst.num_uavs):
            if j == m:
                continue
            r = float(np.hypot(*(st.xy[j] - bs)))
            assert (R[j - 1] if j else 0.0) - 1e-6 <= r <= R[j] + 1e-6


def test_paper_scenario_order_follows_angles(paper):
    for inst in paper.values():
        seq = cstp_sequence(inst)
        assert sorted(seq) == list(range(inst.num_cps))
        ang, _ = angles(inst)
        assert np.all(np.diff(ang[seq]) >= 0)


# -- the sequence ------------------------------------------------------------------
def test_sequence_angles_and_ties():
    # angles 90, 0, 45, 45 (tie: the nearer first), 0 (tie with CP 1: nearer first), 315 degrees
    cps = [((0, 500), 1), ((800, 0), 1), ((300, 300), 1), ((100, 100), 1), ((200, 0), 1), ((400, -400), 1)]
    inst = make_instance(cps, 1)
    assert cstp_sequence(inst) == [4, 1, 3, 2, 0, 5]
    # equal angle and distance: CP index decides
    inst = make_instance([((300, 300), 1), ((300, 300), 1), ((0, 100), 1)], 1)
    assert cstp_sequence(inst) == [0, 1, 2]
    # the angle is measured about the BS, not the origin
    inst = make_instance([((100, 50), 1), ((150, 0), 1)], 1, bs=(100.0, 0.0))
    assert cstp_sequence(inst) == [1, 0]


# -- edge cases ----------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(EDGE_CASES))
def test_edge_cases_feasible(name):
    inst = make_instance(**EDGE_CASES[name], name=name)
    res = run_method("cstp", inst)
    assert res.report.feasible
    check_structure(inst, res)


def test_single_cp_is_a_hover():
    inst = make_instance(**EDGE_CASES["one-cp-three-uavs"])
    res = run_method("cstp", inst)
    assert res.plan.completion_time == pytest.approx(7.0)
    # UAVs on the ray to the CP: 0 and 1 inside at 2500 R_j / R_2, UAV 2 at the CP
    xy = res.stage_plan.stages[0].xy
    assert np.allclose(xy, [[2500 / 3, 0], [5000 / 3, 0], [2500, 0]], atol=1e-6)


def test_cp_near_bs_relaxes_the_region():
    # UAV 0 serves a CP 22 m from the BS; with r_u2u = 700 < r_u2b = 1000, UAV 1 cannot stay in
    # its ring (>= 1000 m) within 700 m of it: its region constraint is dropped there
    inst = make_instance(**EDGE_CASES["all-in-region-1-unequal-ranges"])
    res = run_method("cstp", inst)
    assert res.info["relaxed"] > 0


def test_close_pair_keeps_d_safe():
    for name in ("close-pair-across-regions", "close-pair-one-region"):
        inst = make_instance(**EDGE_CASES[name])
        res = run_method("cstp", inst)
        assert res.report.margins.d_safe >= 0


def test_via_stages_split_a_swing_through_the_bs():
    # a chain on +x and one on -x: flying straight, the UAVs cross near the BS
    inst = make_instance([((2500, 0), 5), ((-2500, 1), 5)], 3, d_safe=60.0)
    placer = _Placer(inst, 0.1)
    X = placer.configure(2, np.array([2500.0, 0.0]), None)
    Y = placer.configure(2, np.array([-2500.0, 1.0]), None)
    assert _bad_pairs(X, Y, inst.d_safe)
    Z = _via(placer, X, Y, 2, 4)
    assert Z
    chain = [X] + Z + [Y]
    for a, b in zip(chain[:-1], chain[1:]):
        assert not _bad_pairs(a, b, inst.d_safe)
    for z in Z:
        assert placer.ok(2, z[2], z)
    with pytest.raises(PlanningError):
        _via(placer, X, Y, 2, 0)


# -- a tiny instance worked out by hand ------------------------------------------------
def test_tiny_instance_by_hand():
    # The instance of test_ttp.tiny_instance: A = (500, 0) of UAV 0, B = (1400, 0) and
    # C = (1200, 500) of UAV 1; ranges 1000 m, v_max 10 m/s, hovers 10, 20, 5 s.
    # Angles: A and B 0 deg (a tie; A is nearer), C 22.6 deg: the sequence is A, B, C.
    # Sweep 1: stage A: UAV 1 on the ray just inside its ring, (1000, 0) (500 m from A);
    #   stage B: UAV 0 stays at A (900 m from B); stage C: UAV 0 stays (|AC| = 860 m).
    #   Flights 400 + 538.516 + 538.516 (C back to (1000, 0)) = 1477.03 m: T = 35 + 147.70 s
    #   (the planner keeps 0.1 m inside the ring where it can: (1000.1, 0), 0.014 s less).
    # Sweep 2 starts from the last stage: at stage A, UAV 1 stays at C (in its ring, 860 m from A).
    #   Flights 0 + |CB| + |BC| = 1077.03 m: T = 35 + 107.703 = 142.703 s, which is kept.
    # TTP on the same instance: 264.875 s (test_ttp.py).
    inst = tiny_instance()
    res = run_method("cstp", inst)
    bc = math.sqrt(200**2 + 500**2)
    assert res.info["sequence"] == [0, 1, 2]
    assert res.info["pass_times"][0] == pytest.approx(35 + (400 + 2 * bc) / 10, abs=0.02)
    assert res.plan.completion_time == pytest.approx(35 + 2 * bc / 10, abs=1e-3)
    assert res.plan.completion_time == pytest.approx(142.703, abs=1e-3)
    xy = [st.xy for st in res.stage_plan.stages]
    assert np.allclose(xy[0], [[500, 0], [1200, 500]], atol=1e-6)
    assert np.allclose(xy[1], [[500, 0], [1400, 0]], atol=1e-6)
    assert np.allclose(xy[2], [[500, 0], [1200, 500]], atol=1e-6)
    ttp = run_method("ttp", inst)
    assert res.plan.completion_time < ttp.plan.completion_time


def test_options():
    inst = tiny_instance()
    sp, info = plan_cstp(inst, passes=1)
    assert len(info["pass_times"]) == 1
    assert verify(inst, sp).feasible
    with pytest.raises(InputError, match="passes"):  # a bad option, refused before planning
        plan_cstp(inst, passes=0)


# -- random instances ---------------------------------------------------------------------
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_instances())
def test_random_instances_feasible(inst):
    res = run_method("cstp", inst)
    assert res.report.feasible
    check_structure(inst, res)
