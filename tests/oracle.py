"""An independent, sampling-based check of plans, used only to test the verifier.

It shares no code with :mod:`seamless.verify`: positions come from
``np.interp`` and connectivity from ``scipy.sparse.csgraph``. Sampling can
miss a short violation, so the tests compare it with the exact verifier in the
direction that sampling can vouch for.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import connected_components

from seamless.instance import Instance
from seamless.plan import Plan


def positions(plan: Plan, times: np.ndarray) -> np.ndarray:
    """``(len(times), M, 2)`` positions, from strictly increasing knots."""
    out = np.empty((len(times), len(plan.uavs), 2))
    for m, tr in enumerate(plan.uavs):
        out[:, m, 0] = np.interp(times, tr.t, tr.xy[:, 0])
        out[:, m, 1] = np.interp(times, tr.t, tr.xy[:, 1])
    return out


def sample_times(plan: Plan, n: int) -> np.ndarray:
    T = float(plan.uavs[0].t[-1])
    knots = np.concatenate([tr.t for tr in plan.uavs])
    return np.unique(np.concatenate([np.linspace(0.0, T, n), knots]))


def connected(instance: Instance, uav_xy: np.ndarray, shrink_u2b: float = 0.0) -> np.ndarray:
    """Connectivity at every sample of ``uav_xy`` (``(n, M, 2)``), by boolean matrix powers."""
    n, M, _ = uav_xy.shape
    bs = np.broadcast_to(np.asarray(instance.bs, float), (n, 1, 2))
    nodes = np.concatenate([bs, uav_xy], axis=1)
    d = np.linalg.norm(nodes[:, :, None, :] - nodes[:, None, :, :], axis=3)
    r = np.full((M + 1, M + 1), instance.r_u2u)
    r[0, :] = r[:, 0] = instance.r_u2b - shrink_u2b
    adj = (d <= r + 1e-3).astype(np.int64)
    reach = adj.copy()
    for _ in range(M):
        reach = ((reach @ adj) > 0).astype(np.int64)
    return reach[:, 0, :].all(axis=1)


def connected_at(instance: Instance, uav_xy: np.ndarray, shrink_u2b: float = 0.0) -> bool:
    """Connectivity at one instant, by scipy's connected components."""
    nodes = np.vstack([np.asarray(instance.bs, float)[None, :], uav_xy])
    d = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
    r = np.full_like(d, instance.r_u2u)
    r[0, :] = r[:, 0] = instance.r_u2b - shrink_u2b
    n_comp, _ = connected_components((d <= r + 1e-3).astype(int), directed=False)
    return n_comp == 1


def disconnected_times(instance: Instance, plan: Plan, n: int = 4001) -> np.ndarray:
    times = sample_times(plan, n)
    return times[~connected(instance, positions(plan, times))]


def min_separation(plan: Plan, n: int = 4001) -> float:
    times = sample_times(plan, n)
    pos = positions(plan, times)
    M = pos.shape[1]
    best = np.inf
    for i in range(M):
        for j in range(i + 1, M):
            best = min(best, float(np.min(np.linalg.norm(pos[:, i] - pos[:, j], axis=1))))
    return best
