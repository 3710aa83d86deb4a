"""Tests of SN clustering, Algorithm 1 (MODEL.md section 3)."""

import dataclasses
import math

import numpy as np
import pytest

from seamless.channel import hover_time, r_g2u
from seamless.clustering import Clustering, cluster_sns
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
    assert c.k == c.k_initial + c.num_rounds - 1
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
