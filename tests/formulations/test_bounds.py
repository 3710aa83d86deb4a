"""Lower bounds for the four problems (formulations/bounds): exactness on tiny cases and validity against plans.

Every solve uses one thread and a short time limit on instances of at most
seven CPs; the file is meant to run in well under a minute.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formulations.bounds import DEFAULTS, INGREDIENTS, PROBLEMS, ingredients_for, problem_bound
from formulations.bounds.collection import collection_lp, hover_conflict_part
from formulations.bounds.common import hovers, visit_distances
from formulations.bounds.flight import occupancy_rows, tour_model
from heuristics.base import PlanningError, run_method
from seamless.errors import InputError
from seamless.generate import generate_instance
from seamless.instance import CP, Instance
from seamless.method import NARROWER, plan_counts_for

TL = 20.0


def hand(cps, num_uavs, r=2000.0, v=30.0) -> Instance:
    return Instance("hand", (0.0, 0.0), num_uavs, r, r, v, 30.0, tuple(CP(xy, h, u) for xy, h, u in cps))


# -- brute force ---------------------------------------------------------------------------------
def _cycles(group):
    """Every closed visiting order of a group (the first member fixed), as lists of edges."""
    if len(group) <= 1:
        return [[]]
    if len(group) == 2:
        return [[(group[0], group[1]), (group[1], group[0])]]
    out = []
    for rest in itertools.permutations(group[1:]):
        if rest[0] > rest[-1]:
            continue  # the reversed order has the same edges
        seq = (group[0],) + rest
        out.append([(seq[i], seq[(i + 1) % len(seq)]) for i in range(len(seq))])
    return out


def brute_force(instance: Instance, occupancy: bool, with_hover: bool = True) -> float:
    """min over assignments and tour orders of the tour model's objective, by enumeration."""
    K, M = instance.num_cps, instance.num_uavs
    D = visit_distances(instance.cp_xy) / instance.v_max
    h = hovers(instance) if with_hover else np.zeros(K)
    aggs = occupancy_rows(instance, D, with_hover) if occupancy else []
    best = math.inf
    for lab in itertools.product(range(M), repeat=K):
        groups = [[k for k in range(K) if lab[k] == m] for m in range(M)]
        options = []
        for g in groups:  # per group: (own value, aggregate contributions) of every order
            opts = []
            for cyc in _cycles(g):
                own = sum(D[a, b] for a, b in cyc) + float(h[g].sum())
                opts.append((own, [sum(a.w[p, q] for p, q in cyc) + float(a.g[g].sum()) for a in aggs]))
            options.append(opts)
        for pick in itertools.product(*options):
            val = max(o for o, _ in pick)
            for i, a in enumerate(aggs):
                val = max(val, sum(ag[i] for _, ag in pick) / a.c)
            best = min(best, val)
    return best


@pytest.mark.parametrize("K,M,seed", [(5, 2, 0), (6, 3, 1), (7, 2, 2), (6, 2, 3), (5, 3, 4), (7, 3, 5)])
def test_no_backhaul_equals_brute_force(K, M, seed):
    inst = generate_instance(K, M, seed)
    res = tour_model(inst, assignment="joint", occupancy=False, with_hover=True, time_limit=TL, threads=1)
    assert res.optimal
    assert res.bound == pytest.approx(brute_force(inst, occupancy=False), rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("K,M,seed", [(5, 2, 10), (6, 3, 11), (6, 2, 12), (5, 3, 13), (6, 3, 14)])
def test_occupancy_equals_brute_force(K, M, seed):
    inst = generate_instance(K, M, seed)
    for with_hover in (True, False):
        res = tour_model(inst, assignment="joint", occupancy=True, with_hover=with_hover, time_limit=TL, threads=1)
        assert res.optimal
        assert res.bound == pytest.approx(brute_force(inst, True, with_hover), rel=1e-6, abs=1e-6)


def test_region_tours_are_t_low_even_with_an_ilp_tour():
    # with every CP fixed to its owner and no occupancy rows the tour model is eq. (28) itself; one region holds
    # 14 CPs, so its exact tour comes from the TSP ILP (a HiGHS solve with its own thread count) between the
    # model's own solves, which must not break them
    from heuristics.bound import lower_bound

    inst = generate_instance(16, 2, 3, fill=0.45)
    assert max(len(inst.cps_of(m)) for m in range(2)) >= 13
    res = tour_model(inst, assignment="region", occupancy=False, with_hover=True, time_limit=TL, threads=1)
    assert res.optimal and res.status == "Optimal"
    # equal up to the tolerances the tour model takes off (2e-3 m per edge, 1e-6 s per hover)
    assert res.bound == pytest.approx(lower_bound(inst).t_low, rel=1e-6, abs=(2e-3 / inst.v_max + 2e-6) * inst.num_cps)


def test_occupancy_binds_where_the_rings_are_crowded():
    # two UAVs, four CPs 3.5 km out (beyond r_u2b = 2 km): at most one UAV may be beyond R_1 at a time, so the
    # far hovers and flights add up on one clock; without the backhaul two UAVs would split them
    cps = [((3500.0 * math.cos(a), 3500.0 * math.sin(a)), 20.0, 1) for a in (0.1, 0.5, 0.9, 1.3)]
    inst = hand(cps, 2)
    free = tour_model(inst, assignment="joint", occupancy=False, with_hover=True, time_limit=TL, threads=1)
    occ = tour_model(inst, assignment="joint", occupancy=True, with_hover=True, time_limit=TL, threads=1)
    assert occ.optimal and free.optimal
    assert occ.bound > free.bound + 10
    assert occ.bound == pytest.approx(brute_force(inst, True), rel=1e-6)


# -- collection ----------------------------------------------------------------------------------
def test_collection_lp_by_hand():
    # three CPs near the BS (every pair connectable) and two UAVs: at most two at once, fractionally.
    # hovers 10, 20, 30: min sum x_G with x_bc = 20, x_ac = 10 covers all: 30 = max(30, 60 / 2)
    inst = hand([((300.0, 0.0), 10.0, 0), ((0.0, 300.0), 20.0, 0), ((200.0, 200.0), 30.0, 0)], 2)
    v, opt = collection_lp(inst, "joint", threads=1)
    assert opt and v == pytest.approx(30.0, abs=1e-5)
    # equal hovers 10 on an odd cycle of pairs: the LP takes 5 s of each pair (15 s); stages cannot (20 s)
    inst = hand([((300.0, 0.0), 10.0, 0), ((0.0, 300.0), 10.0, 0), ((200.0, 200.0), 10.0, 0)], 2)
    v, _ = collection_lp(inst, "joint", threads=1)
    assert v == pytest.approx(15.0, abs=1e-5)
    assert hover_conflict_part(inst, assignment="joint").value == pytest.approx(20.0, abs=1e-5)


def test_collection_lp_leaves_out_only_sets_that_cannot_connect():
    # ranges 2 km, two UAVs. A (3 km east) and B (3 km north) each need the other UAV as a relay, and C (500 m
    # east) is 2.5 km from A: no pair can be collected with no UAV left to relay, so collection is sequential
    inst = hand([((3000.0, 0.0), 10.0, 1), ((0.0, 3000.0), 20.0, 1), ((500.0, 0.0), 5.0, 0)], 2)
    v, _ = collection_lp(inst, "joint", threads=1)
    assert v == pytest.approx(35.0, abs=1e-5)
    # move C to 1.5 km east: C's collector reaches the BS and A (1.5 km away), so {A, C} may share time
    inst = hand([((3000.0, 0.0), 10.0, 1), ((0.0, 3000.0), 20.0, 1), ((1500.0, 0.0), 5.0, 0)], 2)
    v, _ = collection_lp(inst, "joint", threads=1)
    assert v == pytest.approx(30.0, abs=1e-5)


# -- the combination ---------------------------------------------------------------------------------
def test_bad_input():
    inst = generate_instance(3, 2, 0)
    with pytest.raises(InputError, match="problem"):
        problem_bound(inst, "p3-joint")
    for tl in (-1.0, 0.0, math.nan, math.inf):
        with pytest.raises(InputError, match="time_limit"):
            problem_bound(inst, "p1-joint", time_limit=tl)
    with pytest.raises(InputError, match="threads"):
        problem_bound(inst, "p1-joint", threads=0)
    with pytest.raises(InputError, match="ingredients"):
        problem_bound(inst, "p1-joint", ingredients=("no-such",))
    with pytest.raises(InputError, match="not valid for p1-joint"):
        problem_bound(inst, "p1-joint", ingredients=("t-low",))


def test_validity_table():
    for name, widest in INGREDIENTS.items():
        for p in PROBLEMS:
            assert (name in ingredients_for(p)) == (p in NARROWER[widest])
    for p, names in DEFAULTS.items():
        assert set(names) <= set(ingredients_for(p))
        if p.endswith("joint"):
            assert "t-low" not in names


def test_result_json_and_parts():
    inst = generate_instance(4, 2, 7)
    res = problem_bound(inst, "p2-region", time_limit=TL, threads=1)
    d = res.to_dict()
    assert set(d) == {"problem", "lower_bound", "certified", "parts", "wall_s", "t_low"}
    assert d["problem"] == "p2-region" and d["certified"]
    assert [p["name"] for p in d["parts"]] == list(DEFAULTS["p2-region"])
    for p, part in zip(d["parts"], res.parts):
        assert set(p) == {"name", "value", "proven", "wall_s", "valid_for", "optimal", "detail"}
        assert tuple(p["valid_for"]) == NARROWER[INGREDIENTS[p["name"]]]
    assert d["lower_bound"] == max(p["value"] for p in d["parts"] if p["proven"])
    assert d["t_low"]["t_low"] == pytest.approx(res.t_low.t_low) and "certified" in d["t_low"]
    assert res.lower_bound <= run_method("pmtp", inst).completion_time + 1e-4  # stage-milp-region included
    joint = problem_bound(inst, "p1-joint", time_limit=TL, threads=1)
    assert all(p.name != "t-low" for p in joint.parts) and joint.to_dict()["t_low"]["certified"]


def test_bound_meets_the_optimum_with_one_uav():
    # one UAV, every CP within r_u2b: PMTP flies the exact TSP tour and collects, which is optimal for every
    # problem; the no-backhaul bound proves it
    inst = hand([((300.0, 0.0), 10.0, 0), ((900.0, 800.0), 20.0, 0), ((100.0, 1500.0), 15.0, 0),
                 ((1200.0, 100.0), 12.0, 0), ((700.0, 300.0), 9.0, 0)], 1)
    T = run_method("pmtp", inst).completion_time
    for p in PROBLEMS:
        b = problem_bound(inst, p, time_limit=TL, threads=1)
        assert b.certified
        assert T - 1e-3 <= b.lower_bound <= T + 1e-6


def _plans(inst):
    out = []
    for name in ("pmtp", "cstp", "ttp"):
        try:
            o = run_method(name, inst)
        except PlanningError:
            continue
        out.append((name, o.plan_problem, o.completion_time))
    return out


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(K=st.integers(1, 5), M=st.integers(1, 3), seed=st.integers(0, 10_000))
def test_every_bound_is_below_every_verified_plan(K, M, seed):
    # each ingredient once, against every plan of a problem it bounds (PMTP's and CSTP's are p2-region plans,
    # TTP's a p1 plan); the stage MILP's dual bound is the stage MILP's own tests' business
    inst = generate_instance(K, M, seed)
    plans = _plans(inst)
    for name, widest in INGREDIENTS.items():
        if name.startswith("stage-milp"):
            continue
        part = problem_bound(inst, widest, time_limit=TL, threads=1, ingredients=(name,)).parts[0]
        assert part.proven and part.value is not None
        for method, pp, T in plans:
            if plan_counts_for(pp, widest):
                assert part.value <= T + 1e-4 + 1e-6 * T, (name, method)


def test_p1_bounds_below_the_time_indexed_milp_plan():
    # a joint P1 plan of the time-indexed MILP on a tiny grid (verified): every p1-joint ingredient is below it
    from formulations.time_solve import solve_time_milp
    from seamless.verify import verify

    inst = hand([((1500.0, 0.0), 12.0, 0), ((2600.0, 900.0), 15.0, 1), ((600.0, 1800.0), 10.0, 0)], 2)
    res = solve_time_milp(inst, dt=20, assignment="joint", time_limit=20, threads=1)
    assert res.plan is not None and verify(inst, res.plan).feasible
    b = problem_bound(inst, "p1-joint", time_limit=TL, threads=1)
    assert all(part.value <= res.plan.completion_time + 1e-4 for part in b.parts)
