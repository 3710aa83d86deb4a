"""Starting structures for joint mode that do not follow the region division.

PMTP's structure gives every ring to one UAV; a joint plan may instead let a
few UAVs each take one *sector* of the CPs (the BS sits at a corner of the
area, so the angle about it orders the CPs from one side to the other) while
the rest relay. :func:`sector_structures` builds such structures:

1. for ``c = 2 .. min(M, MAX_COLLECTORS)`` collectors, cut the CPs sorted
   by angle about the BS into ``c`` contiguous sectors, the cuts chosen to
   balance the sectors' estimated work (tour length over ``V_max`` plus
   hover; tours by nearest neighbour and 2-opt); for ``c = 2`` every cut is
   tried, for more collectors the cuts are placed at equal shares of hover;
2. each collector visits its sector along its tour, starting at the CP
   nearest the BS, in either direction; the ``i``-th CP of every collector
   forms stage ``i`` (the collectors advance in lockstep, and the asynchronous
   re-optimisation later lets each run at its own pace);
3. a stage whose collectors cannot all be linked to the BS by the remaining
   UAVs (:func:`heuristics.p1_place.place_stage`) is split into one stage per
   collector.

Collectors are the UAVs ``M - c .. M - 1`` (labels are arbitrary in joint mode).
"""

from __future__ import annotations

import numpy as np

from heuristics.p1_place import Structure, place_stage, stage_feasible
from seamless.instance import Instance

__all__ = ["sector_structures", "tour_order", "MAX_COLLECTORS"]

MAX_COLLECTORS = 2  # sectors for 3 or 4 collectors were tried: at the paper's scale every one was far
# slower than PMTP (1389-1949 s against 1033 s on k40-s1) and cost up to 6 s of CPU to evaluate


def tour_order(xy: np.ndarray) -> list[int]:
    """A short closed tour through ``xy`` (nearest neighbour from point 0, then 2-opt), as indices."""
    n = len(xy)
    if n <= 2:
        return list(range(n))
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    order, left = [0], set(range(1, n))
    while left:
        last = order[-1]
        nxt = min(left, key=lambda j: (d[last, j], j))
        order.append(nxt)
        left.remove(nxt)
    improved = True
    while improved:
        improved = False
        for i in range(n - 1):
            for j in range(i + 2, n if i > 0 else n - 1):
                a, b, c, e = order[i], order[i + 1], order[j], order[(j + 1) % n]
                if d[a, c] + d[b, e] < d[a, b] + d[c, e] - 1e-9:
                    order[i + 1:j + 1] = order[i + 1:j + 1][::-1]
                    improved = True
    return order


def _work(instance: Instance, ks: list[int], cache: dict) -> float:
    key = tuple(ks)
    if key not in cache:
        if not ks:
            cache[key] = 0.0
        else:
            xy = instance.cp_xy[ks]
            o = tour_order(xy)
            pts = xy[o]
            length = float(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1).sum()) if len(ks) > 1 else 0.0
            cache[key] = length / instance.v_max + float(instance.hover[ks].sum())
    return cache[key]


def _sectors(instance: Instance, c: int, cache: dict) -> list[list[int]]:
    """``c`` contiguous sectors by angle about the BS, balanced by estimated work."""
    xy = instance.cp_xy - np.asarray(instance.bs, float)
    ang = np.arctan2(xy[:, 1], xy[:, 0])
    order = [int(k) for k in np.lexsort((np.hypot(xy[:, 0], xy[:, 1]), ang))]
    K = len(order)
    if c == 2:
        best = None
        for cut in range(1, K):
            a, b = order[:cut], order[cut:]
            w = max(_work(instance, a, cache), _work(instance, b, cache))
            if best is None or w < best[0] - 1e-9:
                best = (w, [a, b])
        return best[1]
    share = np.cumsum([float(instance.hover[k]) for k in order])
    total = share[-1] if K else 0.0
    cuts = [0] + [int(np.searchsorted(share, total * i / c)) for i in range(1, c)] + [K]
    cuts = sorted(set(min(max(x, 0), K) for x in cuts))
    return [order[a:b] for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def _sequence(instance: Instance, ks: list[int], reverse: bool) -> list[int]:
    """A sector's CPs along its tour, from the CP nearest the BS, one way or the other."""
    if not ks:
        return []
    o = [ks[i] for i in tour_order(instance.cp_xy[ks])]
    d = np.hypot(*(instance.cp_xy[o] - np.asarray(instance.bs, float)).T)
    i = int(np.argmin(d))
    o = o[i:] + o[:i]
    if reverse:
        o = o[:1] + o[1:][::-1]
    return o


def sector_structures(instance: Instance) -> list[tuple[str, Structure]]:
    """Sector starts (module docstring), each with a name, for ``c = 2 .. M`` collectors."""
    M, K = instance.num_uavs, instance.num_cps
    xy = instance.cp_xy
    out: list[tuple[str, Structure]] = []
    cache: dict = {}
    for c in range(2, min(M, K, MAX_COLLECTORS) + 1):
        sectors = _sectors(instance, c, cache)
        if len(sectors) < 2:
            continue
        collectors = list(range(M - len(sectors), M))
        for flip in (False, True):
            seqs = [_sequence(instance, ks, reverse=(flip != bool(i % 2))) for i, ks in enumerate(sectors)]
            stages: list[tuple[tuple[int, int], ...]] = []
            for i in range(max(len(q) for q in seqs)):
                group = [(collectors[a], q[i]) for a, q in enumerate(seqs) if i < len(q)]
                pins = {m: xy[k] for m, k in group}
                want = {m: np.asarray(instance.bs, float) + 1.0 * m for m in range(M) if m not in pins}
                if len(group) > 1 and (not stage_feasible(instance, pins)
                                       or place_stage(instance, pins, want, pull=0) is None):
                    stages.extend((p,) for p in group)
                else:
                    stages.append(tuple(sorted(group)))
            out.append((f"sectors{len(sectors)}{'-flip' if flip else ''}", tuple(stages)))
    return out
