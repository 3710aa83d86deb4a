"""Tests of the exact TSP solver (heuristics/tsp.py) and the TSPLIB reader."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from heuristics.tsp import DP_AUTO_MAX_FREE, DP_MAX_FREE, TourResult, path_length, solve_tsp
from heuristics.tsplib import euc_2d_matrix, load_tsplib
from seamless.errors import InputError, UnreadableInput

# Public TSPLIB instances kept in the repository, with their proven optima
# (EUC_2D lengths); source and citation in tests/data/README.md.
TSPLIB = Path(__file__).resolve().parents[1] / "data"
TSPLIB_OPTIMA = {"eil51": 426, "berlin52": 7542, "st70": 675}


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------


def euclidean(points: np.ndarray) -> np.ndarray:
    return np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(-1))


def brute_force(d: np.ndarray, start: int | None = None, end: int | None = None) -> float:
    """Optimal length by enumerating all orders (itertools.permutations)."""
    n = len(d)
    if start is None and end is not None:  # a path ending at `end`, reversed
        start, end = end, None
    if n <= 1:
        return 0.0
    if start is None:  # closed tour: fix node 0 first and last
        first, last = 0, 0
    else:
        first, last = start, end
    inner = [v for v in range(n) if v not in (first, last)]
    orders = list(itertools.permutations(inner))
    perms = np.array(orders, dtype=np.intp).reshape(len(orders), len(inner))
    cols = [np.full((len(perms), 1), first), perms]
    if last is not None:
        cols.append(np.full((len(perms), 1), last))
    seq = np.hstack(cols)
    return float(d[seq[:, :-1], seq[:, 1:]].sum(axis=1).min())


def check_result(r: TourResult, d: np.ndarray, start: int | None, end: int | None) -> None:
    """Structural invariants of every result."""
    n = len(d)
    closed = start is None and end is None
    assert sorted(r.order) == list(range(n))
    if closed and n:
        assert r.order[0] == 0
        if n >= 3:
            assert r.order[1] < r.order[-1]
    if start is not None:
        assert r.order[0] == start
    if end is not None:
        assert r.order[-1] == end
    assert r.length == pytest.approx(path_length(d, r.order, closed=closed), rel=1e-12, abs=1e-12)
    assert r.lower_bound <= r.length
    assert 0.0 <= r.gap <= 1.0
    if r.proven_optimal:
        assert r.lower_bound == r.length and r.gap == 0.0


def random_ends(rng: np.random.Generator, n: int, kind: str) -> tuple[int | None, int | None]:
    if kind == "closed":
        return None, None
    a, b = (int(v) for v in rng.choice(n, size=2, replace=False))
    return {"fixed": (a, b), "start": (a, None), "end": (None, b)}[kind]


# --------------------------------------------------------------------------
# hand-checked instances
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["dp", "ilp"])
def test_unit_square(method):
    # Corners listed as (0,0), (1,1), (1,0), (0,1). The optimal tour walks the
    # perimeter, 4 sides of length 1: 0 -> 2 -> 1 -> 3 -> 0, length 4. Any tour
    # using a diagonal uses both (sqrt 2 each) plus two sides: 2 + 2 sqrt 2.
    pts = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    r = solve_tsp(pts, method=method)
    assert r.order == (0, 2, 1, 3)
    assert r.length == pytest.approx(4.0)
    assert r.proven_optimal and r.lower_bound == r.length and r.gap == 0.0
    assert r.method == method


@pytest.mark.parametrize("method", ["dp", "ilp"])
def test_path_on_a_line(method):
    # Nodes at x = 0, 3, 1, 2 (node 0 at x=0, node 1 at x=3, ...).
    # Path 0 -> 1 with fixed ends: sweep left to right, 0,2,3,1, length 3.
    # Path from node 2 (x=1), free end: go left to x=0 first (1), then to
    # x=3 (3): 2,0,3,1, length 4; going right first costs 1 + 1 + 3 = 5.
    # Path ending at node 2: the reverse, 1,3,0,2, length 4.
    pts = np.array([[0.0, 0.0], [3.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    r = solve_tsp(pts, start=0, end=1, method=method)
    assert r.order == (0, 2, 3, 1) and r.length == pytest.approx(3.0) and r.proven_optimal
    r = solve_tsp(pts, start=2, method=method)
    assert r.order == (2, 0, 3, 1) and r.length == pytest.approx(4.0) and r.proven_optimal
    r = solve_tsp(pts, end=2, method=method)
    assert r.order == (1, 3, 0, 2) and r.length == pytest.approx(4.0) and r.proven_optimal
    # Closed tour: out and back, 2 * 3 = 6.
    assert solve_tsp(pts, method=method).length == pytest.approx(6.0)


def test_trivial_sizes():
    assert solve_tsp(dist=np.zeros((0, 0))).order == ()
    r = solve_tsp(points=np.zeros((0, 2)))
    assert (r.order, r.length, r.proven_optimal, r.method) == ((), 0.0, True, "trivial")
    r = solve_tsp(points=np.array([[5.0, 5.0]]))
    assert (r.order, r.length, r.lower_bound, r.gap) == ((0,), 0.0, 0.0, 0.0)
    d2 = np.array([[0.0, 3.0], [3.0, 0.0]])
    r = solve_tsp(dist=d2)  # there and back again: 2 * 3
    assert (r.order, r.length, r.method) == ((0, 1), 6.0, "trivial")
    assert solve_tsp(dist=d2, start=1, end=0).order == (1, 0)
    assert solve_tsp(dist=d2, start=1).order == (1, 0)
    assert solve_tsp(dist=d2, end=1).order == (0, 1)
    assert solve_tsp(dist=d2, start=1).length == 3.0
    d3 = np.array([[0, 1, 2], [1, 0, 4], [2, 4, 0]])
    assert solve_tsp(dist=d3, method="ilp").length == 7.0  # the only triangle
    r = solve_tsp(dist=d3, start=1, end=2)  # 1 -> 0 -> 2
    assert (r.order, r.length, r.method) == ((1, 0, 2), 3.0, "trivial")


def test_identical_points_have_zero_length():
    for method in ("dp", "ilp"):
        r = solve_tsp(np.zeros((6, 2)), method=method)
        assert r.length == 0.0 and r.gap == 0.0 and r.proven_optimal


def test_auto_threshold():
    rng = np.random.default_rng(7)
    n = DP_AUTO_MAX_FREE + 1  # closed tour: node 0 is fixed, n - 1 free
    assert solve_tsp(rng.random((n, 2))).method == "dp"
    assert solve_tsp(rng.random((n + 1, 2))).method == "ilp"
    assert solve_tsp(rng.random((n + 1, 2)), start=0, end=1).method == "dp"


# --------------------------------------------------------------------------
# against brute force
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["dp", "ilp"])
@pytest.mark.parametrize("kind", ["closed", "fixed", "start", "end"])
def test_random_points_against_brute_force(method, kind):
    rng = np.random.default_rng(12345)
    for n in range(3, 10):
        for _ in range(2):
            pts = rng.random((n, 2)) * 100
            d = euclidean(pts)
            start, end = random_ends(rng, n, kind)
            r = solve_tsp(pts, start=start, end=end, method=method)
            check_result(r, d, start, end)
            assert r.length == pytest.approx(brute_force(d, start, end), rel=1e-9)
            assert r.proven_optimal
            assert r.method in (method, "trivial")


@st.composite
def integer_instances(draw):
    """Symmetric, non-metric integer matrices with many ties, and ends."""
    n = draw(st.integers(min_value=0, max_value=8))
    upper = draw(st.lists(st.integers(0, 6), min_size=n * (n - 1) // 2, max_size=n * (n - 1) // 2))
    d = np.zeros((n, n))
    d[np.triu_indices(n, 1)] = upper
    d = d + d.T
    kind = draw(st.sampled_from(["closed", "fixed", "start", "end"] if n >= 2 else ["closed"]))
    nodes = st.integers(0, n - 1)
    a = draw(nodes) if kind != "closed" else None
    b = draw(nodes.filter(lambda v: v != a)) if kind == "fixed" else None
    start, end = {"closed": (None, None), "fixed": (a, b), "start": (a, None), "end": (None, a)}[kind]
    return d, start, end


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(integer_instances(), st.sampled_from(["dp", "ilp"]))
def test_integer_matrices_against_brute_force(instance, method):
    d, start, end = instance
    r = solve_tsp(dist=d, start=start, end=end, method=method)
    check_result(r, d, start, end)
    assert r.length == brute_force(d, start, end)
    assert r.proven_optimal and r.lower_bound == r.length


def test_dp_and_ilp_agree_beyond_brute_force():
    rng = np.random.default_rng(99)
    for n, kind in [(12, "closed"), (13, "fixed"), (12, "start")]:
        pts = rng.random((n, 2))
        start, end = random_ends(rng, n, kind)
        a = solve_tsp(pts, start=start, end=end, method="dp")
        b = solve_tsp(pts, start=start, end=end, method="ilp")
        check_result(a, euclidean(pts), start, end)
        check_result(b, euclidean(pts), start, end)
        assert a.length == pytest.approx(b.length, rel=1e-9)
        assert a.proven_optimal and b.proven_optimal


# --------------------------------------------------------------------------
# TSPLIB
# --------------------------------------------------------------------------


def _tsplib_file(name: str) -> Path:
    path = TSPLIB / f"{name}.tsp"
    assert path.is_file(), f"TSPLIB instance {path} is missing from tests/data/"
    return path


@pytest.mark.parametrize("name", sorted(TSPLIB_OPTIMA))
def test_tsplib_optimum(name):
    file_name, points, optimum = load_tsplib(_tsplib_file(name))
    assert file_name == name and optimum == TSPLIB_OPTIMA[name]
    d = euc_2d_matrix(points)
    r = solve_tsp(dist=d)
    check_result(r, d, None, None)
    assert r.method == "ilp"
    assert r.length == TSPLIB_OPTIMA[name]
    assert r.proven_optimal and r.lower_bound == r.length and r.gap == 0.0


def test_tsplib_open_path_is_bounded_by_tour():
    _, points, _ = load_tsplib(_tsplib_file("eil51"))
    d = euc_2d_matrix(points)
    r = solve_tsp(dist=d, start=0, end=1)
    check_result(r, d, 0, 1)
    assert r.proven_optimal
    # A 0 -> 1 path closed by the edge (1, 0) is a tour, so it is no shorter
    # than the optimal tour minus d[0, 1]; a free-end path from 0 is no longer.
    assert r.length + d[0, 1] >= 426
    free = solve_tsp(dist=d, start=0)
    assert free.proven_optimal and free.length <= r.length


# --------------------------------------------------------------------------
# time limit
# --------------------------------------------------------------------------


def test_time_limited_solve_returns_tour_and_valid_bound():
    _, points, optimum = load_tsplib(_tsplib_file("st70"))
    d = euc_2d_matrix(points)
    for limit in (0.01, 0.1):
        r = solve_tsp(dist=d, time_limit=limit, method="ilp")
        check_result(r, d, None, None)
        assert 0 < r.lower_bound <= optimum <= r.length  # the bound is proven
        assert r.proven_optimal == (r.length == optimum == r.lower_bound)
        assert r.wall_s < limit + 2.0


def test_time_limited_open_path_on_generated_instance():
    pts = np.random.default_rng(3).random((90, 2)) * 1000
    r = solve_tsp(pts, start=4, end=9, time_limit=0.05)
    check_result(r, euclidean(pts), 4, 9)
    assert r.method == "ilp" and 0 < r.lower_bound <= r.length


# --------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------

SQUARE = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(dist=np.zeros((3, 4))), "dist"),
        (dict(dist=np.zeros(3)), "dist"),
        (dict(dist=[[0.0, 1.0], [2.0, 0.0]]), "dist[0, 1]"),
        (dict(dist=np.array([[0.0, np.nan], [np.nan, 0.0]])), "dist"),
        (dict(dist=np.array([[0.0, np.inf], [np.inf, 0.0]])), "dist"),
        (dict(dist=-SQUARE), "dist[0, 1]"),
        (dict(dist=[["a", "b"], ["c", "d"]]), "dist"),
        (dict(points=np.zeros((3, 3))), "points"),
        (dict(points=np.array([[0.0, np.nan]])), "points"),
        (dict(points=np.zeros((3, 2)), dist=SQUARE), "points/dist"),
        (dict(), "points/dist"),
        (dict(dist=SQUARE, start=1, end=1), "end"),
        (dict(dist=SQUARE, start=3), "start"),
        (dict(dist=SQUARE, start=-1), "start"),
        (dict(dist=SQUARE, end=5), "end"),
        (dict(dist=SQUARE, start=1.0), "start"),
        (dict(dist=SQUARE, start=True), "start"),
        (dict(dist=SQUARE, method="greedy"), "method"),
        (dict(dist=SQUARE, time_limit=0), "time_limit"),
        (dict(dist=SQUARE, time_limit=-1.0), "time_limit"),
        (dict(dist=SQUARE, time_limit=float("nan")), "time_limit"),
        (dict(dist=SQUARE, time_limit="1"), "time_limit"),
        (dict(points=np.random.default_rng(0).random((DP_MAX_FREE + 2, 2)), method="dp"), "method"),
    ],
)
def test_bad_input_raises(kwargs, field):
    with pytest.raises(InputError) as info:
        solve_tsp(**kwargs)
    assert info.value.field == field


def test_near_symmetric_matrix_is_accepted():
    d = SQUARE.copy()
    d[0, 1] += 1e-13
    assert solve_tsp(dist=d).length == pytest.approx(4.0)


# --------------------------------------------------------------------------
# TSPLIB reader
# --------------------------------------------------------------------------


def test_load_tsplib_small_file(tmp_path):
    f = tmp_path / "tiny.tsp"
    f.write_text(
        "NAME : tiny\nTYPE: TSP\nCOMMENT : a square; optimal tour length 40\n"
        "DIMENSION : 4\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n"
        "1 0 0\n2 10 0\n4 0 10\n3 10 10\nEOF\n"
    )
    name, points, optimum = load_tsplib(f)
    assert name == "tiny" and optimum == 40
    np.testing.assert_array_equal(points, [[0, 0], [10, 0], [10, 10], [0, 10]])
    assert solve_tsp(dist=euc_2d_matrix(points)).length == 40


def test_load_tsplib_without_optimum_and_errors(tmp_path):
    f = tmp_path / "a.tsp"
    f.write_text("NAME: a\nCOMMENT: no bound here\nDIMENSION: 2\nEDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 1 1\n")
    assert load_tsplib(f)[2] is None
    g = tmp_path / "b.tsp"
    g.write_text("NAME: b\nDIMENSION: 2\nEDGE_WEIGHT_TYPE: GEO\nNODE_COORD_SECTION\n1 0 0\n2 1 1\n")
    with pytest.raises(UnreadableInput):
        load_tsplib(g)
    h = tmp_path / "c.tsp"
    h.write_text("NAME: c\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 1 1\n")
    with pytest.raises(UnreadableInput):
        load_tsplib(h)
    with pytest.raises(UnreadableInput):
        load_tsplib(tmp_path / "missing.tsp")


def test_euc_2d_rounding():
    # nint rounds halves up: |(0,0)-(1.5,2)| = 2.5 -> 3 (numpy.round would give 2);
    # sqrt(2) = 1.414 -> 1; |(1,1)-(1.5,2)| = sqrt(1.25) = 1.118 -> 1.
    m = euc_2d_matrix(np.array([[0.0, 0.0], [1.0, 1.0], [1.5, 2.0]]))
    assert m.tolist() == [[0, 1, 3], [1, 0, 1], [3, 1, 0]]
    assert m.dtype == np.int64
