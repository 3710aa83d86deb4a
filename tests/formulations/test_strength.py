"""The plain big-M stage MILP and each strengthening solve the same problem (issue 4, item 9).

Pure reformulations (multi-commodity flow, exact big-M and hull collector, symmetry
breaking, the sorted-matching hover cut) must give the plain lower variant's optimum.
Cuts that are valid for the *exact* model (tour bounds, ``T_low``, segment flight cuts)
may cut off polygon-only points of the lower variant, so there the optimum lies between the
plain lower variant's and the certified upper bound. The plain bound is never above the
optimum.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from formulations.milp_solve import lp_relaxation_bound, solve_milp
from formulations.solve import solve_stage_milp
from formulations.stage_cuts import (hover_conflict_bound, hover_sync_groups, joint_partition_bounds, relay_cannot_join,
                                     stage_groups)
from formulations.stage_milp import MilpOptions
from heuristics.bound import lower_bound
from seamless.generate import generate_instance

CASES = [((4, 2, 0), "region"), ((4, 2, 7), "region"), ((3, 2, 1), "joint")]
PLAIN = dict(flow="single", cuts=False, symmetry=False, big_m="naive")
SAME = [dict(flow="multi"), dict(big_m="tight"), dict(symmetry=True), dict(hover_sync=True)]
TIGHTER = [dict(conflicts=True, hover_conflict=True, joint_bounds=True), dict(flow="multi", big_m="tight", cuts=True, symmetry=True,
                                                        hover_sync=True, segment_cuts=100)]


def _opts(inst, mode, **kw):
    t_low = tours = None
    if mode == "region":
        lb = lower_bound(inst)
        t_low, tours = lb.t_low, tuple(u.tour_lower_bound for u in lb.per_uav)
    return MilpOptions(assignment=mode, t_low=t_low, tour_bounds=tours, **(PLAIN | kw))


@pytest.fixture(scope="module")
def solved():
    out = {}
    for (k, m, s), mode in CASES:
        inst = generate_instance(k, m, s)
        plain, _ = solve_milp(inst, _opts(inst, mode), time_limit=20)
        cert = solve_stage_milp(inst, assignment=mode, time_limit=20, variants=("lower",))
        out[(k, m, s, mode)] = (inst, plain, cert)
    return out


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}")
def test_plain_bound_below_optimum(case, solved):
    (k, m, s), mode = case
    inst, plain, cert = solved[(k, m, s, mode)]
    assert plain.proven_optimal
    assert cert.status == "optimal"
    assert plain.bound <= cert.upper_bound + 1e-6
    lp = lp_relaxation_bound(inst, _opts(inst, mode))
    assert lp is not None and lp <= plain.bound + 1e-6


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}")
def test_strengthenings_keep_the_optimum(case, solved):
    (k, m, s), mode = case
    inst, plain, cert = solved[(k, m, s, mode)]
    for kw in SAME:
        run, _ = solve_milp(inst, _opts(inst, mode, **kw), time_limit=20)
        assert run.proven_optimal, kw
        assert run.objective == pytest.approx(plain.objective, rel=1e-6, abs=1e-6), kw
    for kw in TIGHTER:
        run, _ = solve_milp(inst, _opts(inst, mode, **kw), time_limit=20)
        assert run.proven_optimal, kw
        assert plain.objective - 1e-6 <= run.objective <= cert.upper_bound + 1e-6, kw
    # the default model with the tangent rounds reaches the certified optimum from below
    assert cert.lower_bound <= cert.upper_bound + 1e-6
    # the optimal plan's stages are allowed groups, and its total hover is at least the conflict bound
    plan = cert.plan
    groups = set(stage_groups(inst, mode))
    assert all(tuple(sorted(k for _, k in st.serve)) in groups for st in plan.stages if st.serve)
    assert sum(plan.hovers(inst)) >= hover_conflict_bound(inst, mode) - 1e-6
    assert hover_conflict_bound(inst, mode) >= hover_sync_groups(inst, mode) - 1e-9
    t_part, f_part = joint_partition_bounds(inst)
    assert t_part <= cert.upper_bound + 1e-6 and f_part <= sum(plan.flights(inst)) + 1e-6
    if mode == "region":  # the owners' assignment is one of those enumerated
        assert t_part <= lower_bound(inst).t_low + 1e-6


def test_plain_options_through_the_sandwich():
    inst = generate_instance(4, 2, 0)
    res = solve_stage_milp(inst, time_limit=20, variants=("lower",), refine=False, oa_rounds=0,
                           use_warm_start=False, use_tour_bounds=False, **PLAIN)
    assert res.options["big_m"] == "naive" and res.options["warm_start"] is None
    assert res.runs[0].proven_optimal
    assert res.lower_bound <= res.upper_bound + 1e-6


def test_hover_sync_is_the_least_total_hover():
    # brute force over every grouping of a tiny region instance: stages are tuples with at most one CP per UAV
    inst = generate_instance(5, 2, 3)
    hov = inst.hover
    best = np.inf
    ks = list(range(inst.num_cps))
    for labels in itertools.product(range(inst.num_cps), repeat=inst.num_cps):
        groups: dict[int, list[int]] = {}
        for k, g in zip(ks, labels):
            groups.setdefault(g, []).append(k)
        if any(len({inst.cps[k].uav for k in g}) < len(g) for g in groups.values()):
            continue
        best = min(best, sum(max(hov[k] for k in g) for g in groups.values()))
    assert hover_sync_groups(inst, "region") == pytest.approx(best)
    # joint: at most M per stage
    best_j = np.inf
    for labels in itertools.product(range(inst.num_cps), repeat=inst.num_cps):
        groups = {}
        for k, g in zip(ks, labels):
            groups.setdefault(g, []).append(k)
        if any(len(g) > inst.num_uavs for g in groups.values()):
            continue
        best_j = min(best_j, sum(max(hov[k] for k in g) for g in groups.values()))
    assert hover_sync_groups(inst, "joint") == pytest.approx(best_j)


def test_relay_conflicts_by_hand():
    from seamless.instance import CP, Instance

    # BS at 0, ranges 1000: UAVs at (1500, 0) and (-1500, 0) need two relays; one free UAV cannot join both
    inst = Instance("hand", (0.0, 0.0), 3, 1000.0, 1000.0, 10.0, 30.0,
                    (CP((1500.0, 0.0), 5.0, 0), CP((-1500.0, 0.0), 7.0, 1), CP((0.0, 1500.0), 3.0, 2)))
    assert relay_cannot_join(inst, [np.array([1500.0, 0]), np.array([-1500.0, 0])], 1) is True
    # both on the same side: one relay at (750, 0) reaches the BS and both
    assert relay_cannot_join(inst, [np.array([1500.0, 0]), np.array([1500.0, 300.0])], 1) is False
    assert relay_cannot_join(inst, [np.array([500.0, 0])], 0) is False
    assert relay_cannot_join(inst, [np.array([1500.0, 0])], 0) is True
    # no two CPs can share a stage here, so the hover bound is the sum of all hovers
    assert hover_conflict_bound(inst, "region") == pytest.approx(15.0)
    assert hover_sync_groups(inst, "region") == pytest.approx(7.0)


def test_new_options_are_checked():
    from seamless.errors import InputError

    with pytest.raises(InputError):
        MilpOptions(big_m="loose")
    with pytest.raises(InputError):
        MilpOptions(segment_cuts=-1)
    assert replace(MilpOptions(), backhaul=False).backhaul is False
