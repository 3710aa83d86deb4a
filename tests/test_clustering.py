"""Tests of SN clustering, Algorithm 1 (docs/model.md section 3), and of the K search."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.cluster import KMeans

from benchmarks.speed import REFERENCE_CONFIGS, fingerprint, load_reference
from seamless.channel import hover_time, r_g2u
from seamless.clustering import Clustering, _try_k, cluster_sns, search_k
from seamless.errors import InputError
from seamless.scenario import Scenario, ScenarioParams, generate_scenario

PAPER = ScenarioParams()
R_G2U = r_g2u(PAPER)
# A 3 km square with the paper's channel: a handful of clusters, fast to run.
SMALL = ScenarioParams(area_x=3000.0, area_y=3000.0, num_sns=300)


def check_limits(c: Clustering, scenario: Scenario, r: float) -> None:
    xy = np.asarray(scenario.sns_xy)
    n_th = scenario.params.n_th
    assert c.labels.shape == (len(xy),)
    assert c.centroids.shape == (c.k, 2) and c.hover.shape == (c.k,) and c.sizes.shape == (c.k,)
    assert set(np.unique(c.labels)) == set(range(c.k))
    assert np.array_equal(np.bincount(c.labels, minlength=c.k), c.sizes)
    dist = np.hypot(*(xy - c.centroids[c.labels]).T)
    assert dist.max() <= r and c.d_max == pytest.approx(dist.max())
    assert c.sizes.max() <= n_th and c.n_max == c.sizes.max()
    assert c.k_initial == math.ceil(len(xy) / n_th)
    assert c.num_rounds == len(c.k_tried) == len(set(c.k_tried)) and c.k in c.k_tried
    assert c.every_k_tried == set(range(c.k_initial, c.k)).issubset(c.k_tried)
    for j in range(c.k):
        members = xy[c.labels == j]
        assert np.allclose(c.centroids[j], members.mean(axis=0))


@pytest.mark.parametrize("method", ["kmeans", "balanced"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_small_scenarios_respect_limits(method, seed):
    p = ScenarioParams(area_x=3000.0, area_y=2000.0, num_sns=120, n_th=15)
    s = generate_scenario(p, seed)
    r = 700.0
    c = cluster_sns(s, r, method=method)
    check_limits(c, s, r)
    assert c.method == method


@pytest.mark.parametrize("method", ["kmeans", "balanced"])
def test_paper_scenario_respects_limits(method):
    s = generate_scenario(PAPER, 0)
    c = cluster_sns(s, R_G2U, method=method)
    check_limits(c, s, R_G2U)
    assert c.k >= 17


def test_capacity_binds():
    # Radius far too large to matter: only N_th drives K.
    p = ScenarioParams(area_x=1000.0, area_y=1000.0, num_sns=100, n_th=10)
    s = generate_scenario(p, 5)
    for method in ("kmeans", "balanced"):
        c = cluster_sns(s, 1e6, method=method)
        check_limits(c, s, 1e6)
    # Balanced clusters meet the cap at the first K when N = K * N_th is attainable.
    assert cluster_sns(s, 1e6, method="balanced").num_rounds == 1


def test_reproducible_by_seed():
    s = generate_scenario(SMALL, 11)
    for method in ("kmeans", "balanced"):
        a = cluster_sns(s, R_G2U, seed=4, method=method)
        b = cluster_sns(s, R_G2U, seed=4, method=method)
        assert np.array_equal(a.labels, b.labels)
        assert np.array_equal(a.centroids, b.centroids)
    # Default seed: the scenario's.
    assert np.array_equal(cluster_sns(s, R_G2U).labels, cluster_sns(s, R_G2U, seed=11).labels)


def test_seeds_may_differ():
    s = generate_scenario(SMALL, 11)
    results = {tuple(cluster_sns(s, R_G2U, seed=k).labels) for k in range(4)}
    assert len(results) > 1


def test_hover_is_eq5():
    s = generate_scenario(dataclasses.replace(SMALL, num_sns=200), 2)
    c = cluster_sns(s, R_G2U)
    xy = np.asarray(s.sns_xy)
    for j in range(c.k):
        m = c.labels == j
        expected = hover_time(xy[m], s.sns_bits[m], c.centroids[j], s.params)
        assert c.hover[j] == pytest.approx(expected, rel=1e-12)
    assert np.all(c.hover > 0)


def test_method_from_params():
    s = generate_scenario(dataclasses.replace(SMALL, num_sns=100, clustering="balanced"), 1)
    assert cluster_sns(s, R_G2U).method == "balanced"


def test_cap_error():
    s = generate_scenario(ScenarioParams(num_sns=200), 0)
    with pytest.raises(InputError, match=r"max_k = 5: no K in \[4, 5\]"):
        cluster_sns(s, 100.0, max_k=5)
    with pytest.raises(InputError, match=r"max_k = 2: below the starting K"):
        cluster_sns(s, R_G2U, max_k=2)


def test_coincident_sns_over_capacity():
    # 5 SNs on one spot, N_th = 2: no K separates them.
    p = ScenarioParams(num_sns=5, n_th=2)
    s = Scenario(p, np.full((5, 2), 10.0), np.full(5, 1e7))
    with pytest.raises(InputError, match=r"max_k = 5: no K"):
        cluster_sns(s, R_G2U, method="kmeans")
    c = cluster_sns(s, R_G2U, method="balanced")
    assert c.sizes.max() <= 2 and c.sizes.sum() == 5


def test_bad_arguments():
    s = generate_scenario(ScenarioParams(num_sns=10), 0)
    with pytest.raises(InputError, match=r"method = 'dbscan'"):
        cluster_sns(s, R_G2U, method="dbscan")
    with pytest.raises(InputError, match=r"r_g2u = -1.0"):
        cluster_sns(s, -1.0)


def test_result_read_only():
    c = cluster_sns(generate_scenario(dataclasses.replace(SMALL, num_sns=50), 0), R_G2U)
    with pytest.raises(ValueError):
        c.labels[0] = 3


def test_bad_search_arguments():
    s = generate_scenario(ScenarioParams(num_sns=10), 0)
    with pytest.raises(InputError, match=r"search = 'bisect'"):
        cluster_sns(s, R_G2U, search="bisect")
    for bad in (-1.0, float("nan"), "1e7", True):
        with pytest.raises(InputError, match=r"sequential_work = "):
            cluster_sns(s, R_G2U, sequential_work=bad)


# ----------------------------------------------------------- the K search


def first_pass(outcomes, k0):
    return next((k0 + i for i, ok in enumerate(outcomes) if ok), None)


@settings(max_examples=400, deadline=None)
@given(outcomes=st.lists(st.booleans(), min_size=1, max_size=80), k0=st.integers(1, 40),
       budget=st.integers(0, 90))
def test_search_k_claims(outcomes, k0, budget):
    """What search_k promises, for any sequence of test outcomes (monotone or not)."""
    k_max = k0 + len(outcomes) - 1
    k, tried = search_k(lambda k: outcomes[k - k0], k0, k_max, lambda k: 1.0, budget)
    first = first_pass(outcomes, k0)
    assert len(tried) == len(set(tried)) and all(k0 <= t <= k_max for t in tried)
    if first is None:
        assert k is None and sorted(tried) == list(range(k0, k_max + 1))
        return
    assert k is not None and outcomes[k - k0]
    assert k == k0 or (k - 1 in tried and not outcomes[k - 1 - k0])
    assert k >= first
    if set(range(k0, k)) <= set(tried):
        assert k == first
    if budget >= first - k0 + 1:  # Algorithm 1 ends within the one-by-one phase
        assert k == first and tried == tuple(range(k0, first + 1))


@settings(max_examples=300, deadline=None)
@given(n=st.integers(1, 5000), first=st.integers(0, 5000), k0=st.integers(1, 300), budget=st.integers(0, 20))
def test_search_k_monotone(n, first, k0, budget):
    """On a monotone test the search returns the first pass, in O(budget + log n) tries."""
    first = min(first, n - 1)
    k, tried = search_k(lambda k: k - k0 >= first, k0, k0 + n - 1, lambda k: 1.0, budget)
    assert k == k0 + first
    assert len(tried) <= budget + 2 * math.ceil(math.log2(n + 1)) + 2


def test_search_k_sequential_is_algorithm_1():
    # A pass at K = 5 after which K = 6..8 fail and K = 9 passes.
    outcomes = {3: False, 4: False, 5: True, 6: False, 7: False, 8: False, 9: True}
    assert search_k(outcomes.__getitem__, 3, 9) == (5, (3, 4, 5))
    # With no one-by-one budget: doubling 4, 6 (fail), 10 capped to 9 (pass), bisection 7, 8 (fail).
    assert search_k(outcomes.__getitem__, 3, 9, lambda k: 1.0, 0) == (9, (3, 4, 6, 9, 7, 8))


scenarios = st.builds(
    lambda n, side, n_th, r, seed, method: (
        generate_scenario(ScenarioParams(area_x=side, area_y=side, num_sns=n, n_th=n_th,
                                         clustering=method, kmeans_n_init=2), seed), r),
    n=st.integers(10, 90), side=st.floats(500.0, 4000.0), n_th=st.integers(3, 20),
    r=st.floats(150.0, 1500.0), seed=st.integers(0, 2**16), method=st.sampled_from(["kmeans", "balanced"]))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=scenarios)
def test_fast_search_same_as_sequential(case):
    """The default search gives Algorithm 1's K, labels and centroids, bit for bit, on small scenarios."""
    s, r = case
    a = cluster_sns(s, r, search="auto")
    b = cluster_sns(s, r, search="sequential")
    assert fingerprint(a) == fingerprint(b) and a.every_k_tried
    assert a.k_tried == b.k_tried == tuple(range(b.k_initial, b.k + 1))
    assert np.array_equal(a.labels, b.labels) and np.array_equal(a.centroids, b.centroids)
    check_limits(a, s, r)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=scenarios)
def test_galloping_search_on_real_clusterings(case):
    """With no one-by-one budget the search skips K: what it still promises, on the real clusterer."""
    s, r = case
    p = s.params
    xy = np.asarray(s.sns_xy)
    seq = cluster_sns(s, r, search="sequential")
    fast = cluster_sns(s, r, sequential_work=0)
    check_limits(fast, s, r)
    assert fast.k >= seq.k
    # The clusters at the K found are the sequential search's clusterer at that K, bit for bit.
    at_k = _try_k(xy, fast.k, p.clustering, p.n_th, s.seed, p.kmeans_n_init)
    assert np.array_equal(fast.labels, at_k.labels) and np.array_equal(fast.centroids, at_k.centroids)
    if p.clustering == "kmeans":
        raw = KMeans(fast.k, init="k-means++", n_init=p.kmeans_n_init, random_state=s.seed).fit(xy).labels_
        _, first_index = np.unique(raw, return_index=True)
        assert len(first_index) == fast.k
        assert np.array_equal(np.unique(raw, return_inverse=True)[1], fast.labels)

    def ok(k):
        t = _try_k(xy, k, p.clustering, p.n_th, s.seed, p.kmeans_n_init)
        return t.d_max <= r and t.n_max <= p.n_th

    if fast.k > fast.k_initial:
        assert fast.k - 1 in fast.k_tried and not ok(fast.k - 1)
    if all(ok(k) for k in range(seq.k, fast.k + 1)):  # monotone from Algorithm 1's K on
        assert fast.k == seq.k
    if fast.every_k_tried:
        assert fingerprint(fast)["K"] == seq.k and np.array_equal(fast.labels, seq.labels)


def test_galloping_error_is_algorithm_1s():
    # No K separates 9 coincident SNs with N_th = 2. Doubling steps try K = 5, 6, 8, 9; before the
    # error the K skipped (7) is tried too, so that no K in the range passes is proven, as in Algorithm 1.
    p = ScenarioParams(num_sns=9, n_th=2)
    s = Scenario(p, np.full((9, 2), 10.0), np.full(9, 1e7))
    with pytest.raises(InputError, match=r"max_k = 9: no K in \[5, 9\].*last K tried, 7:"):
        cluster_sns(s, R_G2U, method="kmeans", sequential_work=0)


# -------------------------------------------- paper-scale instances unchanged

REFERENCE = load_reference()


@pytest.mark.parametrize("config,seed", [("kmeans", 0), ("kmeans", 7), ("balanced", 3),
                                         ("kmeans-beta-38.5", 14), ("balanced-beta-38.5", 12)])
def test_paper_scale_clusters_unchanged(config, seed):
    """K, K values tried, d_max, n_max, labels and centroids bit for bit as before the fast search.

    A subset; ``python -m benchmarks.speed`` checks all 80 scenarios.
    """
    p = REFERENCE_CONFIGS[config]
    c = cluster_sns(generate_scenario(p, seed), r_g2u(p))
    assert fingerprint(c) == REFERENCE["paper"][f"{config}/s{seed}"]
    assert c.every_k_tried
