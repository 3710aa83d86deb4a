"""Plane geometry for the planners: points constrained to intersections of annuli.

Every placement rule of the planners asks for a point ``q`` that lies within a
range of one point (a link), at least ``d_safe`` from others (separation), and
inside a disk or ring about the BS (a region). Each of these is an *annulus*
``r_min <= ||q - c|| <= r_max`` (``r_min = 0`` for a disk, ``r_max = inf`` for
the outside of a disk), so the feasible set is an intersection of annuli.

Two exact solvers work on such sets:

- :func:`closest_point`: the point of the set nearest a target. The optimum
  is the target itself, or lies on a boundary circle: the target's projection
  onto that circle, or an end of a feasible arc, which is where two circles
  cross. Checking these finitely many candidates is exact.
- :func:`least_detour_point`: the point minimising ``||a - q|| + ||q - b||``,
  problem (P3) of the paper. If the segment ``ab`` meets the set, the detour is
  zero and a point of the segment is returned (the ends of the segment's
  feasible pieces are its crossings with the circles, so again finitely many
  candidates decide it). Otherwise ``f`` is convex with its minimum off the
  set, so the optimum is on a boundary arc; each arc is searched on a fine grid
  of angles and the best ones refined by bounded scalar minimisation, to
  ``1e-9`` rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

__all__ = ["Annulus", "feasible", "closest_point", "least_detour_point", "paper_p3_point"]

_OUTSIDE = 1e18  # objective outside the set, finite so that Brent's steps stay finite
TOL = 1e-6  # m; slack of feasibility tests inside the planners (the verifier allows 1e-3)


@dataclass(frozen=True)
class Annulus:
    """``r_min <= ||q - centre|| <= r_max``."""

    centre: tuple[float, float]
    r_min: float = 0.0
    r_max: float = math.inf

    @property
    def c(self) -> np.ndarray:
        return np.asarray(self.centre, dtype=float)


def feasible(q: np.ndarray, sets: Sequence[Annulus], tol: float = TOL) -> bool:
    """Whether ``q`` lies in every annulus (to ``tol``)."""
    for a in sets:
        d = float(np.hypot(*(q - a.c)))
        if d < a.r_min - tol or d > a.r_max + tol:
            return False
    return True


def _feasible_many(pts: np.ndarray, sets: Sequence[Annulus], tol: float = TOL) -> np.ndarray:
    """:func:`feasible` for every row of ``pts``."""
    ok = np.ones(len(pts), dtype=bool)
    for a in sets:
        d = np.hypot(pts[:, 0] - a.centre[0], pts[:, 1] - a.centre[1])
        ok &= (d >= a.r_min - tol) & (d <= a.r_max + tol)
    return ok


def _circles(sets: Sequence[Annulus]) -> list[tuple[np.ndarray, float]]:
    out = []
    for a in sets:
        for r in (a.r_min, a.r_max):
            if 0.0 < r < math.inf:
                out.append((a.c, float(r)))
    return out


def _circle_crossings(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> list[np.ndarray]:
    d = float(np.hypot(*(c2 - c1)))
    if d == 0.0 or d > r1 + r2 + TOL or d < abs(r1 - r2) - TOL:
        return []
    a = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
    h = math.sqrt(max(r1 * r1 - a * a, 0.0))
    u = (c2 - c1) / d
    mid = c1 + a * u
    perp = np.array([-u[1], u[0]])
    return [mid + h * perp, mid - h * perp]


def _crossing_points(sets: Sequence[Annulus]) -> list[np.ndarray]:
    circles = _circles(sets)
    pts = []
    for i in range(len(circles)):
        for j in range(i + 1, len(circles)):
            pts.extend(_circle_crossings(*circles[i], *circles[j]))
    return pts


def closest_point(target: np.ndarray, sets: Sequence[Annulus]) -> np.ndarray | None:
    """The point of the intersection of ``sets`` nearest ``target``; ``None`` if empty."""
    target = np.asarray(target, dtype=float)
    if feasible(target, sets):
        return target.copy()
    cands = []
    for c, r in _circles(sets):
        v = target - c
        n = float(np.hypot(*v))
        u = v / n if n > 0 else np.array([1.0, 0.0])
        cands.append(c + r * u)
    cands.extend(_crossing_points(sets))
    best, best_d = None, math.inf
    for q in cands:
        if feasible(q, sets):
            d = float(np.hypot(*(q - target)))
            if d < best_d:
                best, best_d = q, d
    return best


def _segment_circle(a: np.ndarray, b: np.ndarray, c: np.ndarray, r: float) -> list[float]:
    """Parameters ``s`` in ``[0, 1]`` where ``a + s (b - a)`` crosses the circle."""
    d = b - a
    A = float(d @ d)
    if A == 0.0:
        return []
    f = a - c
    B = 2.0 * float(f @ d)
    C = float(f @ f) - r * r
    disc = B * B - 4 * A * C
    if disc < 0:
        return []
    sq = math.sqrt(disc)
    return [s for s in ((-B - sq) / (2 * A), (-B + sq) / (2 * A)) if 0.0 <= s <= 1.0]


def least_detour_point(a: np.ndarray, b: np.ndarray, sets: Sequence[Annulus],
                       grid: int = 720) -> tuple[np.ndarray, float] | None:
    """Solve (P3): ``min ||a - q|| + ||q - b|| - ||a - b||`` over the intersection of ``sets``.

    Returns the point and its detour (m), or ``None`` if the set is empty.
    Where the segment ``ab`` meets the set, the point of it nearest the
    segment's middle among the candidates is returned, with detour 0.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    base = float(np.hypot(*(b - a)))
    # 1. does the segment meet the set?
    params = {0.0, 1.0, 0.5}
    for c, r in _circles(sets):
        params.update(_segment_circle(a, b, c, r))
    on_seg = [s for s in sorted(params) if feasible(a + s * (b - a), sets)]
    if on_seg:
        s = min(on_seg, key=lambda s: abs(s - 0.5))
        return a + s * (b - a), 0.0

    def detour(q: np.ndarray) -> float:
        return float(np.hypot(*(a - q)) + np.hypot(*(q - b))) - base

    best, best_f = None, math.inf
    for q in _crossing_points(sets):
        if feasible(q, sets) and detour(q) < best_f:
            best, best_f = q, detour(q)
    # 2. otherwise the optimum is on a boundary arc
    theta = np.linspace(0.0, 2 * math.pi, grid, endpoint=False)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    step = 2 * math.pi / grid
    for c, r in _circles(sets):
        pts = c[None, :] + r * ring
        ok = _feasible_many(pts, sets)
        if not ok.any():
            continue
        f = np.hypot(*(pts - a).T) + np.hypot(*(pts - b).T) - base
        f = np.where(ok, f, np.inf)
        for i in np.argsort(f)[:2]:
            if not np.isfinite(f[i]):
                break

            def g(t: float, c=c, r=r) -> float:
                q = c + r * np.array([math.cos(t), math.sin(t)])
                return detour(q) if feasible(q, sets) else _OUTSIDE

            res = minimize_scalar(g, bounds=(theta[i] - step, theta[i] + step), method="bounded",
                                  options={"xatol": 1e-9})
            t = float(res.x) if res.fun < _OUTSIDE and res.fun <= f[i] else float(theta[i])
            q = c + r * np.array([math.cos(t), math.sin(t)])
            if feasible(q, sets) and detour(q) < best_f:
                best, best_f = q, detour(q)
    if best is None:
        return None
    return best, max(best_f, 0.0)


def paper_p3_point(p_k: np.ndarray, p1: np.ndarray, p2: np.ndarray, r_u2u: float,
                   relative: bool = True) -> np.ndarray:
    """The paper's closed form for (P3).

    ``q = (X r / sqrt(X^2 + Y^2) + x0, Y r / sqrt(X^2 + Y^2) + y0)`` with
    ``X = x1 + x2`` and ``Y = y1 + y2``. With ``relative`` (the reading that
    makes sense) the coordinates of ``p1`` and ``p2`` are taken relative to
    ``p_k = (x0, y0)``, so ``q`` lies towards the sum of the two directions;
    otherwise literally in absolute coordinates. Either way it lands on the
    circle of radius ``r_U2U`` about ``p_k`` and ignores the region and
    ``D_s``; :func:`least_detour_point` is the exact solution.
    """
    p_k = np.asarray(p_k, float)
    shift = 2 * p_k if relative else np.zeros(2)
    X, Y = np.asarray(p1, float) + np.asarray(p2, float) - shift
    n = math.hypot(X, Y)
    if n == 0.0:
        return p_k + np.array([r_u2u, 0.0])
    return np.array([X * r_u2u / n + p_k[0], Y * r_u2u / n + p_k[1]])
