"""Tests of the verifier (docs/model.md section 5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from seamless.errors import InputError
from seamless.instance import CP, Instance
from seamless.plan import Collection, Plan, Stage, StagePlan, Trajectory
from seamless.verify import verify
from tests import oracle


#: A CP at the BS that needs no collection: an instance has at least one CP (K = 0 is refused),
#: and this one leaves a test of the backhaul or of separation what it was.
IDLE_CP = CP((0.0, 0.0), 0.0, 0)


def make_instance(cps=(IDLE_CP,), num_uavs=2, r=1000.0, r_u2b=None, v_max=100.0, d_safe=30.0) -> Instance:
    return Instance(
        name="test",
        bs=(0.0, 0.0),
        num_uavs=num_uavs,
        r_u2u=r,
        r_u2b=r if r_u2b is None else r_u2b,
        v_max=v_max,
        d_safe=d_safe,
        cps=tuple(cps),
    )


def make_plan(trajs, collect=(), T=None, assignment="region") -> Plan:
    uavs = tuple(Trajectory(np.array(t, float), np.array(xy, float)) for t, xy in trajs)
    return Plan(
        uavs=uavs,
        collect=tuple(Collection(*c) for c in collect),
        completion_time=float(uavs[0].t[-1]) if T is None else T,
        assignment=assignment,
    )


def kinds(report) -> set[str]:
    return {v.kind for v in report.violations}


# -- the relay swap of docs/model.md section 5 --------------------------------------
def relay_swap_plan() -> Plan:
    # A hovers at (900, 0), B at (1800, 0); both fly in step, A to (0, 1800)
    # and B to (0, 900), then back. Each end is a chain BS-A-B or BS-B-A.
    return make_plan(
        [
            ([0, 30, 60], [[900, 0], [0, 1800], [900, 0]]),
            ([0, 30, 60], [[1800, 0], [0, 900], [1800, 0]]),
        ]
    )


def test_an_instance_without_cps_is_refused():
    with pytest.raises(InputError, match=r"cps = \[\]: an instance needs at least one CP"):
        make_instance(cps=())


def test_relay_swap_is_connected_at_every_knot():
    inst = make_instance()
    plan = relay_swap_plan()
    for t in (0.0, 30.0, 60.0):
        assert oracle.connected_at(inst, oracle.positions(plan, np.array([t]))[0])


def test_relay_swap_is_cut_off_mid_segment():
    inst = make_instance()
    report = verify(inst, relay_swap_plan())
    assert not report.feasible
    cuts = [v for v in report.violations if v.kind == "backhaul"]
    assert len(cuts) == 2  # once on the way out, once on the way back
    first = cuts[0]
    assert first.t < 15.0 < first.t_end < 16.0
    assert set(first.uavs) == {0, 1}
    # midway both UAVs are at (450, 900) and (900, 450): sqrt(450^2 + 900^2) = 1006.23 m
    assert first.amount == pytest.approx(np.hypot(450, 900) - 1000, abs=1e-3)
    assert report.margins.u2b == pytest.approx(-(np.hypot(450, 900) - 1000), abs=1e-3)
    # the oracle finds the same interval by sampling
    bad = oracle.disconnected_times(inst, relay_swap_plan(), n=60001)
    assert bad.min() >= first.t - 1e-3 and bad[bad < 30].max() <= first.t_end + 1e-3


# -- separation between waypoints ----------------------------------------------
def test_crossing_uavs_break_d_safe_between_waypoints():
    inst = make_instance(r=5000.0)
    plan = make_plan(
        [
            ([0, 10, 20], [[100, 500], [900, 500], [100, 500]]),
            ([0, 10, 20], [[500, 100], [500, 900], [500, 100]]),
        ]
    )
    # at every knot they are at least 565 m apart ...
    for t in (0.0, 10.0, 20.0):
        p = oracle.positions(plan, np.array([t]))[0]
        assert np.linalg.norm(p[0] - p[1]) > 500
    report = verify(inst, plan)
    sep = [v for v in report.violations if v.kind == "separation"]
    # ... but both pass (500, 500) at t = 5 and t = 15
    assert [v.t for v in sep] == pytest.approx([5.0, 15.0])
    assert all(v.amount == pytest.approx(30.0) for v in sep)
    assert report.margins.d_safe == pytest.approx(-30.0)


# -- the other conditions, one at a time ------------------------------------------
def one_cp_instance(**kw) -> Instance:
    return make_instance(cps=[CP((400.0, 0.0), 10.0, 0)], **kw)


def one_cp_plan(hover_end=14.0, cp_xy=(400, 0), t_back=18.0, back_xy=(0, 0), collect_uav=0):
    # UAV 0 flies 400 m at 100 m/s, collects 10 s, flies back; UAV 1 hovers near the BS.
    return make_plan(
        [
            ([0, 4, hover_end, t_back], [[0, 0], cp_xy, cp_xy, back_xy]),
            ([0, t_back], [[0, 100], [0, 100]]),
        ],
        collect=[(collect_uav, 0, 4.0, hover_end)],
    )


def test_one_cp_plan_is_feasible():
    report = verify(one_cp_instance(), one_cp_plan())
    assert report.feasible, report.summary()
    assert report.completion_time == pytest.approx(18.0)
    assert report.margins.data == pytest.approx(0.0)
    assert report.margins.speed == pytest.approx(0.0)


def test_speed_is_rejected():
    report = verify(one_cp_instance(v_max=90.0), one_cp_plan())
    v = [v for v in report.violations if v.kind == "speed"]
    assert len(v) == 2 and v[0].amount == pytest.approx(40.0)


def test_data_shortfall_is_rejected():
    report = verify(one_cp_instance(), one_cp_plan(hover_end=13.0, t_back=17.0))
    (v,) = [v for v in report.violations if v.kind == "data"]
    assert v.cp == 0 and v.amount == pytest.approx(1.0)


def test_unclosed_tour_is_rejected():
    report = verify(one_cp_instance(), one_cp_plan(back_xy=(50, 0)))
    (v,) = report.violations
    assert v.kind == "closure" and v.amount == pytest.approx(50.0)


def test_collection_away_from_cp_is_rejected():
    report = verify(one_cp_instance(), one_cp_plan(cp_xy=(390, 0)))
    assert kinds(report) == {"position"}
    assert report.violations[0].amount == pytest.approx(10.0)


def test_collection_by_non_owner_is_rejected_in_region_mode_only():
    inst = make_instance(cps=[CP((0.0, 100.0), 0.0, 0)])
    plan = make_plan(
        [([0, 1], [[0, 200], [0, 200]]), ([0, 1], [[0, 100], [0, 100]])], collect=[(1, 0, 0.0, 0.0)]
    )
    assert kinds(verify(inst, plan)) == {"owner"}
    joint = make_plan(
        [([0, 1], [[0, 200], [0, 200]]), ([0, 1], [[0, 100], [0, 100]])],
        collect=[(1, 0, 0.0, 0.0)],
        assignment="joint",
    )
    assert verify(inst, joint).feasible


def test_timing_errors_are_rejected():
    inst = one_cp_instance()
    plan = one_cp_plan()
    bad_T = Plan(plan.uavs, plan.collect, completion_time=17.0)
    assert kinds(verify(inst, bad_T)) == {"timing"}
    short = make_plan(
        [([0, 4, 14, 18], [[0, 0], [400, 0], [400, 0], [0, 0]]), ([0, 10], [[0, 100], [0, 100]])],
        collect=[(0, 0, 4.0, 14.0)],
        T=18.0,
    )
    assert "timing" in kinds(verify(inst, short))


def test_one_uav_collecting_two_cps_at_once_is_rejected():
    inst = make_instance(cps=[CP((0.0, 100.0), 5.0, 0), CP((0.0, 100.0), 5.0, 0)], num_uavs=1)
    plan = make_plan([([0, 5], [[0, 100], [0, 100]])], collect=[(0, 0, 0.0, 5.0), (0, 1, 0.0, 5.0)])
    assert kinds(verify(inst, plan)) == {"overlap"}


# -- stage plans ------------------------------------------------------------------------
# UAV m lives in the band m*W <= y <= m*W + W - GAP of the box 0 <= x <= X. Straight
# flights stay in the band (it is convex), so two UAVs are always GAP >= d_safe apart.
# The BS below the box reaches band 0 only; adjacent bands are in U2U range, others not:
# the chain BS-0-1-...-(M-1) is a tree in range at every stage, and only it.
X, W, GAP, D_SAFE = 800.0, 600.0, 40.0, 30.0
BS = (400.0, -300.0)
R_U2B = float(np.hypot(400.0, 300.0 + W - GAP)) + 1.0
R_U2U = float(np.hypot(X, 2 * W - GAP)) + 1.0


@st.composite
def banded_stage_plans(draw):
    M = draw(st.integers(1, 3))
    S = draw(st.integers(1, 5))
    coord = lambda m: st.tuples(  # noqa: E731
        st.floats(0, X, allow_nan=False), st.floats(m * W, m * W + W - GAP, allow_nan=False)
    )
    xy = [[draw(coord(m)) for m in range(M)] for _ in range(S)]
    hovers = draw(st.lists(st.floats(0, 100, allow_nan=False), min_size=S * M, max_size=S * M))
    served = draw(st.lists(st.booleans(), min_size=S * M, max_size=S * M))
    cps, stages = [], []
    for s in range(S):
        serve = []
        for m in range(M):
            if served[s * M + m]:
                serve.append((m, len(cps)))
                cps.append(CP(xy[s][m], hovers[s * M + m], m))
        tree = [(0, 1)] + [(m, m + 1) for m in range(1, M)]
        stages.append(Stage(np.array(xy[s]), tuple(serve), tuple(tree)))
    if not cps:  # nothing served: an instance still has a CP, one that needs no collection
        cps.append(CP(BS, 0.0, 0))
    inst = Instance(
        name="banded", bs=BS, num_uavs=M, r_u2u=R_U2U, r_u2b=R_U2B, v_max=30.0, d_safe=D_SAFE,
        cps=tuple(cps),
    )
    return inst, StagePlan(tuple(stages))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(banded_stage_plans())
def test_stage_plan_with_kept_trees_is_feasible(case):
    inst, sp = case
    report = verify(inst, sp)
    assert report.feasible, report.summary()
    assert not report.notes
    S = len(sp.stages)
    tau = sum(max((inst.cps[k].hover for _, k in st.serve), default=0.0) for st in sp.stages)
    fly = sum(
        np.max(np.linalg.norm(sp.stages[(s + 1) % S].xy - sp.stages[s].xy, axis=1)) / inst.v_max
        for s in range(S)
    )
    assert report.completion_time == pytest.approx(tau + fly, rel=1e-12, abs=1e-9)
    assert sp.to_plan(inst).completion_time == pytest.approx(tau + fly, rel=1e-12, abs=1e-9)


def test_stage_plan_with_a_broken_tree_is_noted():
    inst = make_instance(num_uavs=1, r=1000.0)
    sp = StagePlan((Stage(np.array([[0.0, 500.0]]), (), ((0, 1),)), Stage(np.array([[0.0, 1500.0]]), (), ((0, 1),))))
    report = verify(inst, sp)
    assert not report.feasible and "backhaul" in kinds(report)
    assert any("beyond its range" in n for n in report.notes)


# -- agreement with the independent sampling check ---------------------------------
@st.composite
def random_plans(draw):
    M = draw(st.integers(1, 3))
    n = draw(st.integers(2, 5))
    pts = st.tuples(st.floats(-1500, 1500, allow_nan=False), st.floats(-1500, 1500, allow_nan=False))
    trajs = []
    times = np.cumsum([0.0] + draw(st.lists(st.floats(1.0, 50.0), min_size=n - 1, max_size=n - 1)))
    for _ in range(M):
        xy = [draw(pts) for _ in range(n - 1)]
        trajs.append((times, xy + [xy[0]]))
    return make_instance(num_uavs=M, r=1000.0, v_max=1e6), make_plan(trajs)


@settings(max_examples=80, deadline=None)
@given(random_plans())
def test_verifier_agrees_with_sampling(case):
    inst, plan = case
    report = verify(inst, plan)
    # soundness: whatever sampling sees broken, the verifier reports
    bad = oracle.disconnected_times(inst, plan, n=2001)
    cut = [v for v in report.violations if v.kind == "backhaul"]
    for t in bad:
        assert any(v.t - 1e-6 <= t <= v.t_end + 1e-6 for v in cut)
    # completeness: a cut-off interval longer than the sampling step is seen
    T = float(plan.uavs[0].t[-1])
    step = T / 2000
    for v in cut:
        if v.t_end - v.t > 2 * step:
            assert len(bad) and np.any((bad >= v.t) & (bad <= v.t_end))
    # separation: the exact minimum is at most the sampled one, and close to it
    if inst.num_uavs > 1:
        sampled = oracle.min_separation(plan, n=20001)
        exact = report.margins.d_safe + inst.d_safe
        assert exact <= sampled + 1e-6
        speeds = max(
            float(np.max(np.linalg.norm(np.diff(tr.xy, axis=0), axis=1) / np.diff(tr.t))) for tr in plan.uavs
        )
        assert sampled - exact <= 2 * speeds * (T / 20000) + 1e-6


@settings(max_examples=40, deadline=None)
@given(random_plans())
def test_u2b_margin_is_the_tightest_shrink(case):
    inst, plan = case
    m = verify(inst, plan).margins.u2b
    assume(m is not None)
    times = oracle.sample_times(plan, 1001)
    pos = oracle.positions(plan, times)
    # shrinking by the margin keeps every sample connected
    assert oracle.connected(inst, pos, shrink_u2b=m - 2e-3).all()


# -- issue 11: the margin bisection at huge scales, and how margins print -------------------------
def test_margin_bisection_ends_at_any_scale():
    """A plan made in a program is not checked against the supported sizes; at 1e15 m one ulp
    is above the bisection's step, which used to loop for ever."""
    import signal

    def hang(*_):
        raise AssertionError("verify did not return within 10 s")

    far = 1e15
    plan = make_plan([([0, 10], [[far, 0], [far, 0]]), ([0, 10], [[0, 100], [0, 100]])])
    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(10)
    try:
        report = verify(make_instance(), plan)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert not report.feasible and "backhaul" in kinds(report)
    assert report.margins.u2b == pytest.approx(-(far - 1000.0), rel=1e-9)


def test_margins_within_the_tolerance_never_print_as_minus_zero():
    from seamless.verify import Margins, Report, fixed

    assert fixed(-0.0004) == "0.000" and fixed(-0.0) == "0.000" and fixed(-0.0006) == "-0.001"
    assert fixed(1.23456) == "1.235" and fixed(-2.5, 1) == "-2.5"
    text = Report(True, 10.0, (), Margins(u2b=-0.0002, u2u=-0.0, d_safe=0.0, speed=-1e-9, data=None)).summary()
    assert "-0.000" not in text and "r_u2b 0.000 m" in text and "speed 0.000 m/s" in text
