"""Shared pieces of the lower bounds: tolerances, ring radii, a small HiGHS model builder.

Tolerances. The verifier (docs/model.md section 5) accepts a collecting UAV within
``POS_TOL = 1e-3`` m of its CP, every link up to ``1e-3`` m beyond its range and
every time up to ``1e-6`` s off. A bound that is to hold for every *verified*
plan therefore uses distances shortened by the position tolerance at both ends
(:func:`visit_distances`), hovers shortened by the time tolerance, and ranges
widened by ``LINK_TOL`` per link (``LINK_TOL = 1 m``, far more than the verifier's
``1e-3`` m, so that a near miss never excludes anything). What no bound can
absorb is the verifier's per-segment speed slack (``1e-3`` m per segment, in any
number of segments): the bounds hold for plans that keep ``v_max`` exactly, up to
that slack, as every bound of the project (``T_low`` included) does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from seamless.instance import Instance

__all__ = ["POS_TOL", "TIME_TOL", "LINK_TOL", "ring_radii", "visit_distances", "hovers", "Part", "Rows", "new_highs",
           "cp_distances_to_bs", "Deadline"]

POS_TOL = 1e-3  # m: a collecting UAV is within this of its CP
TIME_TOL = 1e-6  # s: the verifier's time tolerance
LINK_TOL = 1.0  # m: every range is widened by this per link (>= the verifier's 1e-3 m)


def ring_radii(instance: Instance) -> np.ndarray:
    """``R_i = r_U2B + (i - 1) r_U2U + i LINK_TOL`` for ``i = 1..M`` (index ``i - 1``).

    A UAV ``i`` hops from the BS in the backhaul graph is at most ``R_i`` from it
    (one link to the BS, ``i - 1`` links between UAVs, each widened by the tolerance).
    """
    M = instance.num_uavs
    return np.array([instance.r_u2b + (i - 1) * instance.r_u2u + i * LINK_TOL for i in range(1, M + 1)])


def cp_distances_to_bs(instance: Instance) -> np.ndarray:
    """``||p_k - q_0||`` for every CP."""
    return np.hypot(*(instance.cp_xy - np.asarray(instance.bs, float)).T) if instance.num_cps else np.zeros(0)


def visit_distances(xy: np.ndarray) -> np.ndarray:
    """Pairwise distances less ``2 POS_TOL`` (clipped at 0): what a UAV flies at least between two collections."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    return np.maximum(d - 2 * POS_TOL, 0.0)


def hovers(instance: Instance) -> np.ndarray:
    """Hover times less the verifier's time tolerance (clipped at 0)."""
    return np.maximum(np.asarray(instance.hover, float) - TIME_TOL, 0.0)


@dataclass(frozen=True)
class Part:
    """One ingredient's result.

    ``value`` is a lower bound on the completion time of every feasible plan of
    the problems in ``valid_for``; ``proven`` says it rests only on proven results
    (optima at zero gap, or solver dual bounds; never a heuristic); ``optimal``
    that the relaxation behind it was solved to optimality (so no more can be had
    from it); ``detail`` is free text (status, sizes, what limited it).
    """

    name: str
    value: float | None
    proven: bool
    wall_s: float
    valid_for: tuple[str, ...]
    optimal: bool = False
    detail: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "value": self.value, "proven": self.proven, "wall_s": self.wall_s,
                "valid_for": list(self.valid_for), "optimal": self.optimal, "detail": self.detail}


class Rows:
    """Sparse rows collected for one ``Highs.addRows`` call."""

    def __init__(self) -> None:
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.idx: list[np.ndarray] = []
        self.val: list[np.ndarray] = []

    def add(self, idx, val, lo: float = -np.inf, hi: float = np.inf) -> None:
        self.idx.append(np.asarray(idx, dtype=np.int32))
        self.val.append(np.asarray(val, dtype=float))
        self.lo.append(float(lo))
        self.hi.append(float(hi))

    def __len__(self) -> int:
        return len(self.lo)

    def flush(self, h) -> int:
        """Append the rows to ``h``; returns how many."""
        n = len(self.lo)
        if n:
            starts = np.cumsum([0] + [len(i) for i in self.idx[:-1]]).astype(np.int32)
            idx = np.concatenate(self.idx).astype(np.int32)
            val = np.concatenate(self.val)
            h.addRows(n, np.array(self.lo), np.array(self.hi), idx.size, starts, idx, val)
        self.__init__()
        return n


def new_highs(threads: int | None = None, time_limit: float | None = None):
    """A silent ``highspy.Highs`` (:func:`seamless.highs.quiet_highs`) with the project's thread rule."""
    from seamless.highs import highs_threads, quiet_highs

    highs_threads(threads)
    h = quiet_highs()
    h.setOptionValue("random_seed", 0)
    if threads is not None:
        h.setOptionValue("threads", int(threads))
    if time_limit is not None:
        h.setOptionValue("time_limit", float(time_limit))
    return h


class Deadline:
    """Wall-clock budget of one ingredient."""

    def __init__(self, seconds: float | None) -> None:
        self.t0 = time.perf_counter()
        self.end = None if seconds is None else self.t0 + float(seconds)

    def left(self) -> float:
        return np.inf if self.end is None else max(self.end - time.perf_counter(), 0.0)

    def over(self) -> bool:
        return self.end is not None and time.perf_counter() >= self.end

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0
