"""SN clustering and CP placement (paper Algorithm 1, docs/model.md section 3).

Start at ``K = ceil(N / N_th)``; cluster the SNs; if some SN lies farther
than ``r_G2U`` from its cluster's centroid or some cluster holds more than
``N_th`` SNs, set ``K = K + 1`` and cluster again. The centroids are the
collection points (CPs).

Two clustering methods, chosen by ``ScenarioParams.clustering``:

``"kmeans"``
    Algorithm 1 literally: scikit-learn's ``KMeans`` with k-means++ seeding.
    ``n_init = 10`` restarts (the lowest-inertia one is kept). scikit-learn's
    own default for k-means++ is a single run (``"auto"``); ten restarts cost
    a few tens of milliseconds at ``N = 1000`` and make the clustering, and so
    the K at which Algorithm 1 stops, far less dependent on one unlucky
    seeding.
``"balanced"``
    Size-constrained K-means, one reading of the paper's clusters "with
    approximately equal load": Lloyd's iteration in which every assignment
    step is the exact capacitated assignment (at most ``N_th`` SNs per
    cluster, least total squared distance; a rectangular assignment problem
    with every centroid replicated ``N_th`` times, solved by
    ``scipy.optimize.linear_sum_assignment``), started from the ``"kmeans"``
    solution for the same ``K`` and seed. Each step lowers the K-means
    objective, so the iteration stops (at the latest after
    ``BALANCED_MAX_ITER`` steps) when the labels repeat. The growth rule in
    ``K`` is the same; the size limit then always holds, the radius may still
    fail.

The CP of a cluster is the mean of its SNs (recomputed from the labels, so
that it is exactly the centroid of the returned clusters). Clusters left
empty by the clusterer (only possible with coincident SNs) are dropped.

Finding K
---------
Write ``pass(K)`` for "the clustering at ``K`` puts every SN within
``r_G2U`` of its centroid and at most ``N_th`` SNs in every cluster".
Algorithm 1 returns the *first* ``K >= ceil(N / N_th)`` with ``pass(K)``.
``pass`` is not monotone in ``K``: K-means at ``K + 1`` is a new clustering,
and on 10,000 SNs a ``K`` that passes is often followed by several that fail
(``results/speed.md``). So no search that skips a ``K`` can promise
Algorithm 1's answer, and none here claims to. Two searches, chosen by
``cluster_sns(search=...)``:

``"sequential"``
    Algorithm 1 literally: ``K``, ``K + 1``, ... until ``pass``.
``"auto"`` (default)
    The same one-by-one scan while the work it has spent, the sum of
    ``N * K`` over the ``K`` tried, stays below ``sequential_work``
    (default :data:`SEQUENTIAL_WORK`, ``10^7``); if no ``K`` has passed by
    then, doubling steps from the last ``K`` tried (``+1, +2, +4, ...``)
    up to the first ``K`` that passes, then bisection between the last
    failing and the first passing ``K`` tried. Every ``K`` is clustered
    exactly as ``"sequential"`` clusters it (same clusterer, same seed), so
    what may differ is only which ``K`` is returned. What holds:

    * the result passes both limits, and ``K - 1`` was tried and failed
      (or ``K = ceil(N / N_th)``);
    * it is at least Algorithm 1's ``K``, and equal to it whenever
      Algorithm 1 stops within the budget, or more generally when no ``K``
      that the search skipped below its result passes
      (``Clustering.every_k_tried`` says when none was skipped);
    * if the doubling steps reach ``max_k`` with no pass, the skipped
      ``K`` are tried in increasing order, so the result (or the error that
      no ``K`` passes) is Algorithm 1's.

    Within ``10^7`` lie all the paper-scale runs this project reports
    (1000 SNs: at most 14 values of ``K`` at the paper's parameters, 113 at
    ``gamma_G2U^th = 30`` dB, work up to ``8.3 x 10^6``); they are
    Algorithm 1's exactly. At 10,000 SNs the budget covers about six values
    of ``K`` and the search tries about twenty instead of a hundred.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist
from sklearn.cluster import KMeans
from threadpoolctl import threadpool_limits

from seamless.channel import hover_time
from seamless.errors import InputError
from seamless.scenario import CLUSTERING_METHODS, Scenario

__all__ = ["Clustering", "cluster_sns", "KMEANS_N_INIT", "BALANCED_MAX_ITER", "SEARCHES",
           "SEQUENTIAL_WORK", "search_k"]

#: Restarts of k-means++ per K for ``method="kmeans"``.
KMEANS_N_INIT = 10
#: Most capacitated Lloyd iterations per K for ``method="balanced"``.
BALANCED_MAX_ITER = 100
#: How ``cluster_sns`` looks for K (module docstring, "Finding K").
SEARCHES = ("auto", "sequential")
#: Work (sum of ``N * K`` over the K tried) that ``search="auto"`` spends trying K one by one.
SEQUENTIAL_WORK = 10_000_000


@dataclass(frozen=True, eq=False)
class Clustering:
    """The result of Algorithm 1.

    Attributes
    ----------
    labels
        Cluster of every SN, shape ``(N,)``, values in ``0..K-1``.
    centroids
        CP positions ``p_k``, shape ``(K, 2)`` (m).
    hover
        Hover time ``T_k^h`` of eq. (5) at every CP, shape ``(K,)`` (s).
    sizes
        Number of SNs of every cluster, shape ``(K,)``.
    k_initial
        The starting ``K = ceil(N / N_th)``.
    num_rounds
        How many values of ``K`` were tried (1 when ``k_initial`` sufficed).
    d_max
        Largest SN-to-centroid distance (m), ``<= r_G2U``.
    n_max
        Largest cluster size, ``<= N_th``.
    method
        ``"kmeans"`` or ``"balanced"``.
    k_tried
        The values of ``K`` tried, in the order tried (the last one or, after
        bisection, the smallest passing one is ``k``).
    every_k_tried
        Every ``K`` from ``k_initial`` to ``k`` was tried, so ``k`` is
        Algorithm 1's ``K`` (always so with ``search="sequential"``).
    """

    labels: np.ndarray
    centroids: np.ndarray
    hover: np.ndarray
    sizes: np.ndarray
    k_initial: int
    num_rounds: int
    d_max: float
    n_max: int
    method: str
    k_tried: tuple[int, ...] = ()
    every_k_tried: bool = True

    def __post_init__(self) -> None:
        for name in ("labels", "centroids", "hover", "sizes"):
            arr = np.array(getattr(self, name), copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def k(self) -> int:
        """Number ``K`` of clusters (CPs)."""
        return len(self.centroids)


def _fit_kmeans(xy: np.ndarray, k: int, seed: int | None, n_init: int = KMEANS_N_INIT) -> KMeans:
    model = KMeans(n_clusters=k, init="k-means++", n_init=n_init, random_state=seed)
    # One OpenMP thread: at these sizes it is as fast as several, and on a
    # loaded machine scikit-learn's threads oversubscribe the cores and one
    # fit can take a hundred times longer.
    with threadpool_limits(limits=1, user_api="openmp"), warnings.catch_warnings():
        # Coincident SNs: fewer distinct points than K. Empty clusters are dropped later.
        warnings.filterwarnings("ignore", message="Number of distinct clusters")
        model.fit(xy)
    return model


def _kmeans(xy: np.ndarray, k: int, seed: int | None, n_init: int = KMEANS_N_INIT) -> np.ndarray:
    return np.asarray(_fit_kmeans(xy, k, seed, n_init).labels_)


def _capacitated_assignment(xy: np.ndarray, centroids: np.ndarray, cap: int) -> np.ndarray:
    """Labels minimising the total squared distance with at most ``cap`` per cluster.

    Solved exactly as a rectangular assignment problem: every centroid is
    replicated ``cap`` times (``scipy.optimize.linear_sum_assignment``).
    When the nearest-centroid labels already respect the capacity they are
    optimal and returned directly.
    """
    d2 = cdist(xy, centroids, "sqeuclidean")
    nearest = d2.argmin(axis=1)
    if np.bincount(nearest, minlength=len(centroids)).max() <= cap:
        return nearest
    _, cols = linear_sum_assignment(np.repeat(d2, cap, axis=1))
    return cols // cap


def _balanced(xy: np.ndarray, k: int, cap: int, seed: int | None, n_init: int = KMEANS_N_INIT) -> np.ndarray:
    """Size-constrained Lloyd iteration started from the K-means++ solution."""
    centroids = _fit_kmeans(xy, k, seed, n_init).cluster_centers_
    labels = _capacitated_assignment(xy, centroids, cap)
    for _ in range(BALANCED_MAX_ITER):
        sums = np.zeros_like(centroids)
        np.add.at(sums, labels, xy)
        counts = np.bincount(labels, minlength=k)
        filled = counts > 0
        centroids = centroids.copy()
        centroids[filled] = sums[filled] / counts[filled, None]
        new = _capacitated_assignment(xy, centroids, cap)
        if np.array_equal(new, labels):
            break
        labels = new
    return labels


def _compact(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Renumber labels to ``0..K'-1`` dropping empty clusters; returns labels, sizes."""
    used, inverse, sizes = np.unique(labels, return_inverse=True, return_counts=True)
    return inverse.astype(np.int64), sizes.astype(np.int64)


@dataclass(frozen=True, eq=False)
class _Trial:
    """The clusters at one ``K`` and Algorithm 1's test on them."""

    labels: np.ndarray
    sizes: np.ndarray
    centroids: np.ndarray
    d_max: float
    n_max: int


def _try_k(xy: np.ndarray, k: int, method: str, n_th: int, seed: int | None, n_init: int) -> _Trial:
    """Cluster at ``K = k`` (lines 2-4 of Algorithm 1): labels, sizes, centroids, ``d_max``, ``N_max``."""
    raw = _kmeans(xy, k, seed, n_init) if method == "kmeans" else _balanced(xy, k, n_th, seed, n_init)
    labels, sizes = _compact(raw)
    centroids = np.zeros((len(sizes), 2))
    np.add.at(centroids, labels, xy)
    centroids /= sizes[:, None]
    dist = np.hypot(*(xy - centroids[labels]).T)
    return _Trial(labels, sizes, centroids, float(dist.max()), int(sizes.max()))


def search_k(
    passes: Callable[[int], bool],
    k_initial: int,
    k_max: int,
    work: Callable[[int], float] = float,
    sequential_work: float = math.inf,
) -> tuple[int | None, tuple[int, ...]]:
    """The ``K`` that ``search="auto"`` returns, for any test ``passes``.

    Tries ``k_initial, k_initial + 1, ...`` while the summed ``work(K)`` of
    the ``K`` tried is below ``sequential_work`` (with the default
    ``inf``: Algorithm 1's search); then doubling steps from the last ``K``
    tried to the first that passes; then bisection between the last failing
    and that passing ``K``. If the doubling steps reach ``k_max`` with no
    pass, the skipped ``K`` are tried in increasing order.

    Returns
    -------
    (K, tried)
        ``K`` passes and ``K - 1`` is in ``tried`` and failed (or
        ``K = k_initial``); ``K`` is at least the first passing ``K`` and
        equals it when every ``K`` below it is in ``tried``. ``K`` is None
        when no ``K`` in ``[k_initial, k_max]`` passes (then every one was
        tried). ``tried`` lists each ``K`` tried once, in order.
    """
    tried: list[int] = []

    def test(k: int) -> bool:
        tried.append(k)
        return passes(k)

    spent = 0.0
    k = k_initial
    while True:
        if k > k_max:
            return None, tuple(tried)
        if test(k):
            return k, tuple(tried)
        spent += work(k)
        if spent >= sequential_work:
            break
        k += 1
    lo, step = k, 1  # lo: the largest K known to fail below every pass found
    while True:
        k = min(lo + step, k_max)
        if k == lo:  # k_max reached, no pass: Algorithm 1 over the K skipped
            done = set(tried)
            for k in range(k_initial, k_max + 1):
                if k not in done and test(k):
                    return k, tuple(tried)
            return None, tuple(tried)
        if test(k):
            hi = k
            break
        lo, step = k, 2 * step
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if test(mid):
            hi = mid
        else:
            lo = mid
    return hi, tuple(tried)


def cluster_sns(
    scenario: Scenario,
    r_g2u: float,
    seed: int | None = None,
    max_k: int | None = None,
    *,
    method: str | None = None,
    search: str = "auto",
    sequential_work: float = SEQUENTIAL_WORK,
) -> Clustering:
    """Cluster the SNs and place the CPs by Algorithm 1.

    Parameters
    ----------
    scenario
        The SNs and parameters (``n_th``, ``clustering``, channel).
    r_g2u
        Ground coverage radius (m), e.g. :func:`seamless.channel.r_g2u`.
    seed
        Seed of the clusterer (``random_state``) for every ``K``; default
        ``scenario.seed``. The same seed gives the same clustering.
    max_k
        Largest ``K`` to try; default ``N`` (at ``K = N`` every SN is its own
        cluster, so with ``max_k = N`` the loop can only fail when coincident
        SNs exceed ``N_th``).
    method
        ``"kmeans"`` or ``"balanced"``; default ``scenario.params.clustering``.
    search
        ``"auto"`` or ``"sequential"`` (module docstring, "Finding K"):
        Algorithm 1's one-by-one search, or the same while its work is
        below ``sequential_work`` and doubling steps and bisection beyond.
    sequential_work
        Work budget (sum of ``N * K`` over the ``K`` tried) of the one-by-one
        phase of ``search="auto"``.

    Returns
    -------
    Clustering
        Every SN within ``r_g2u`` of its CP, every cluster of at most
        ``n_th`` SNs.

    Raises
    ------
    InputError
        On a bad ``r_g2u``, ``max_k``, ``method``, ``search`` or
        ``sequential_work``, or when no ``K`` up to the cap meets both
        limits.
    """
    params = scenario.params
    method = params.clustering if method is None else method
    if method not in CLUSTERING_METHODS:
        raise InputError("method", method,
                         f"unknown clustering method; known: {', '.join(CLUSTERING_METHODS)}")
    if search not in SEARCHES:
        raise InputError("search", search, f"unknown K search; known: {', '.join(SEARCHES)}")
    if (isinstance(sequential_work, bool) or not isinstance(sequential_work, (int, float))
            or not sequential_work >= 0):
        raise InputError("sequential_work", sequential_work, "must be a number >= 0")
    if isinstance(r_g2u, bool) or not isinstance(r_g2u, (int, float)) or not r_g2u > 0:
        raise InputError("r_g2u", r_g2u, "must be a number > 0")
    seed = scenario.seed if seed is None else seed
    xy = np.asarray(scenario.sns_xy, dtype=float)
    n = len(xy)
    cap = n if max_k is None else max_k
    if isinstance(cap, bool) or not isinstance(cap, int) or cap < 1:
        raise InputError("max_k", max_k, "must be an integer >= 1")
    cap = min(cap, n)
    k_initial = math.ceil(n / params.n_th)
    if k_initial > cap:
        raise InputError("max_k", max_k,
                         f"below the starting K = ceil(N / n_th) = {k_initial}")

    passing: dict[int, _Trial] = {}  # the clusters of every K that passed (the result is one)
    last: list[_Trial] = []

    def passes(k: int) -> bool:
        t = _try_k(xy, k, method, params.n_th, seed, params.kmeans_n_init)
        last[:] = [t]
        ok = t.d_max <= r_g2u and t.n_max <= params.n_th
        if ok:
            passing[k] = t
        return ok

    budget = math.inf if search == "sequential" else sequential_work
    k, tried = search_k(passes, k_initial, cap, lambda k: float(n * k), budget)
    if k is None:
        final = last[0]
        raise InputError(
            "max_k", max_k if max_k is not None else n,
            f"no K in [{k_initial}, {cap}] puts every SN within r_g2u = {r_g2u:.3f} m of its "
            f"centroid with at most n_th = {params.n_th} SNs per cluster "
            f"(last K tried, {tried[-1]}: d_max = {final.d_max:.3f} m, n_max = {final.n_max})",
        )
    t = passing[k]
    labels, sizes, centroids = t.labels, t.sizes, t.centroids
    hover = np.array([
        hover_time(xy[labels == j], scenario.sns_bits[labels == j], centroids[j], params)
        for j in range(len(sizes))
    ])
    every = set(range(k_initial, k)) <= set(tried)
    return Clustering(labels, centroids, hover, sizes, k_initial, len(tried), t.d_max, t.n_max,
                      method, k_tried=tried, every_k_tried=every)
