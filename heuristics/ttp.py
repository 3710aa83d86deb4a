"""TTP, the paper's first comparison method (section IV; docs/model.md section 9).

    "TTP uses one UAV to complete the data collection of all CPs with the TSP
    path. While the other UAVs, as relays, are always evenly distributed on the
    line between the collecting UAV and the ground BS during the flight to
    ensure the connection."

One UAV, the *collector* (by default the outermost, UAV ``M-1``, so that the
chain BS - 0 - 1 - ... - (M-2) - collector keeps the natural order), visits
every CP along an exact shortest closed tour (:func:`heuristics.tsp.solve_tsp`),
hovering at each for its hover time and flying at ``v_max`` in between. Since
it serves CPs of every region the plan's assignment is ``"joint"``.

Relays. Relay ``j`` (the ``j``-th UAV of the chain, counted from the BS) sits
at ``q_0 + f_j (p - q_0)``, ``p`` the collector's position: an affine function
of ``p``, so while the collector moves on a straight line the relays do too,
with the same knots, and the timed plan is exact. The hop lengths are then
``f_0 d`` (to the BS) and ``(f_{j+1} - f_j) d``, ``d = ||p - q_0||``.

- ``spacing="even"``: ``f_j = (j+1)/M``, the paper's sentence literally. Every
  hop is ``d/M``, so it is in range only while ``d <= M min(r_u2b, r_u2u)``;
  when ``r_u2b != r_u2u`` that fails within ``|r_u2b - r_u2u|`` of the reach
  ``R = r_u2b + (M-1) r_u2u``.
- ``spacing="ranges"``: ``f_j = (r_u2b + j r_u2u) / R``, spacing proportional to
  the ranges. Every hop is its range times ``d / R <= 1``, so the chain is in
  range wherever the collector is within the reach, which holds on the whole
  tour (every CP is, and the disk is convex). Identical to ``"even"`` when the
  two ranges are equal.
- ``spacing="auto"`` (default): ``"even"`` when it keeps every hop in range on
  the whole tour, otherwise ``"ranges"`` (the smallest change).

Near the BS. All the distances between UAVs scale with ``d``: the smallest is
``g d``, ``g`` the smallest gap between consecutive fractions (``1`` counted
as the collector's), so the relays would bunch within ``d_safe`` of each
other once ``d < d_safe / g``. Inside the radius ``rho = 1.5 d_safe / g``
(:data:`NEAR_FACTOR`) the relays stop scaling: they keep the formation they
had on entry and translate rigidly with the collector,
``q_j = p - (1 - f_j) w``, ``w`` the entry point relative to the BS
(``||w|| = rho``). Every distance between UAVs is then constant, at least
``1.5 d_safe``; the collector reaches the BS directly (``rho <= r_u2b`` is
required) and the relays hang off it in a chain of hops ``<= rho``, so the
backhaul holds (through the collector, not through relay 0). Before the
collector leaves the disk at the exit point ``B``, ``w`` turns from the entry
point ``A`` to ``B`` along chords of at most 60 degrees of the circle
(:data:`TURN_STEP`), so ``||w|| >= rho cos 30 deg`` and every distance stays
at least ``1.3 d_safe``. The turn is made while the collector is stationary:
during the longest hover inside the disk, or at ``B`` if the collector only
passes through; only if the turn needs longer than that hover does the
collector wait (reported as ``wait_s``). Outside the disk every distance is at
least ``1.5 d_safe``. On the paper's scenario (BS at a corner, no CP within a
kilometre of it) the disk is never entered.

Completion time: tour length / ``v_max`` + total hover (+ ``wait_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from heuristics.base import PlannerMethod, PlanningError
from heuristics.tsp import solve_tsp
from seamless.instance import Instance
from seamless.method import Options, Progress, option, register
from seamless.plan import Collection, Plan, Trajectory

__all__ = ["TtpOptions", "Ttp", "plan_ttp", "relay_fractions", "SPACINGS"]

SPACINGS = ("auto", "even", "ranges")
NEAR_FACTOR = 1.5  # rho = NEAR_FACTOR d_safe / smallest gap: hops of at least 1.5 d_safe outside the disk
TURN_STEP = math.pi / 3  # largest arc of one chord of the turn: ||w|| >= rho cos(30 deg) = 0.866 rho
_REL = 1e-9  # relative slack of the planner's own range tests


def relay_fractions(instance: Instance, spacing: str = "auto",
                    max_dist: float | None = None) -> tuple[np.ndarray, str]:
    """Fractions ``f_j`` of the ``M-1`` relays along BS -> collector, and the spacing used.

    ``max_dist`` is the largest distance of the collector from the BS (default:
    the farthest CP); ``"auto"`` picks ``"even"`` when it keeps every hop in
    range up to it.
    """
    M = instance.num_uavs
    if spacing not in SPACINGS:
        raise PlanningError(f"ttp: unknown spacing {spacing!r}; known: {', '.join(SPACINGS)}")
    if M == 1:
        return np.zeros(0), "none"
    if max_dist is None:
        xy = instance.cp_xy - np.asarray(instance.bs)
        max_dist = float(np.max(np.hypot(xy[:, 0], xy[:, 1]))) if len(xy) else 0.0
    even_ok = max_dist / M <= min(instance.r_u2b, instance.r_u2u) * (1 + _REL)
    if spacing == "even" and not even_ok:
        raise PlanningError(
            f"ttp: even spacing breaks a hop: the collector gets {max_dist:.3f} m from the BS, "
            f"beyond {M} x min(r_u2b, r_u2u) = {M * min(instance.r_u2b, instance.r_u2u):.3f} m; "
            f"use spacing='ranges' or 'auto'"
        )
    if spacing == "even" or (spacing == "auto" and even_ok):
        return np.arange(1, M) / M, "even"
    R = instance.r_u2b + (M - 1) * instance.r_u2u
    return (instance.r_u2b + np.arange(M - 1) * instance.r_u2u) / R, "ranges"


@dataclass
class _Leg:
    """A piece of the mission on which every UAV moves linearly.

    ``p0 -> p1`` is the collector (relative to the BS). ``rigid``: the relays
    are at ``p - (1 - f_j) w``, ``w`` going linearly ``w0 -> w1``; otherwise at
    ``f_j p``. ``cp`` is the CP collected from the leg's start (hover legs).
    """

    dur: float
    p0: np.ndarray
    p1: np.ndarray
    rigid: bool = False
    w0: np.ndarray | None = None
    w1: np.ndarray | None = None
    cp: int | None = None
    hover: float = 0.0


def _rotate(v: np.ndarray, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _circle_params(a: np.ndarray, b: np.ndarray, rho: float) -> list[float]:
    """Parameters ``s`` in ``(0, 1)`` where ``a + s (b - a)`` crosses ``||x|| = rho``."""
    d = b - a
    A = float(d @ d)
    if A == 0.0:
        return []
    B = 2.0 * float(a @ d)
    C = float(a @ a) - rho * rho
    disc = B * B - 4 * A * C
    if disc <= 0:
        return []
    sq = math.sqrt(disc)
    return [s for s in ((-B - sq) / (2 * A), (-B + sq) / (2 * A)) if 1e-12 < s < 1 - 1e-12]


@dataclass(frozen=True)
class TtpOptions(Options):
    """Options of TTP (module docstring)."""

    collector: int | None = option(None, "the collecting UAV (default M-1, the outermost)", low=0)
    spacing: str = option("auto", "where the relays sit on the segment BS - collector (heuristics/README.md)",
                          choices=SPACINGS)
    start: int | None = option(None, "the CP the tour starts at (default the first of the tour)", low=0)
    tsp_time_limit: float | None = option(
        None, "time limit of every exact TSP solve (s); none: until proven optimal", above=0)


def plan_ttp(instance: Instance, options: TtpOptions | None = None, /,
             **overrides: Any) -> tuple[Plan, dict[str, Any]]:
    """Plan TTP: one UAV collects along an exact TSP tour, the others relay.

    Parameters
    ----------
    instance
        The CP instance.
    options, overrides
        :class:`TtpOptions`:
    collector
        The collecting UAV (default ``M-1``). The relays are the other UAVs in
        index order, the chain running BS - relays - collector.
    spacing
        ``"auto"``, ``"even"`` or ``"ranges"`` (module docstring).
    start
        The CP the tour starts (and the plan begins) at; default the first CP
        of the tour (CP 0), or the first of the tour outside the near-BS disk.
    tsp_time_limit
        Passed to :func:`~heuristics.tsp.solve_tsp`.

    Returns
    -------
    (Plan, info)
        A timed plan with assignment ``"joint"``; ``info`` has the tour, its
        length and bound, the spacing, the fractions, the near-BS radius, the
        number of near-BS passages and the waiting time added.
    """
    o = TtpOptions.build(options, **overrides)
    collector, spacing, start = o.collector, o.spacing, o.start
    M, K = instance.num_uavs, instance.num_cps
    if K == 0:
        raise PlanningError("ttp: the instance has no CP")
    col = M - 1 if collector is None else int(collector)
    if not 0 <= col < M:
        raise PlanningError(f"ttp: no UAV {col}; UAVs are 0..{M - 1}")
    relays = [m for m in range(M) if m != col]
    bs = np.asarray(instance.bs, dtype=float)
    xy = instance.cp_xy - bs  # everything below is relative to the BS
    dist = np.hypot(xy[:, 0], xy[:, 1])
    v = instance.v_max
    f, used = relay_fractions(instance, spacing, float(dist.max()))

    # radius of the near-BS disk where the relays stop scaling
    if M > 1 and instance.d_safe > 0:
        gaps = np.diff(np.concatenate([f, [1.0]]))
        rho = NEAR_FACTOR * instance.d_safe / float(gaps.min())
        if rho > instance.r_u2b or float(gaps.max()) * rho > instance.r_u2u:
            raise PlanningError(
                f"ttp: the near-BS radius rho = {NEAR_FACTOR} d_safe / smallest relay gap = {rho:.3f} m "
                f"must be within r_u2b = {instance.r_u2b:.3f} m (and the largest gap times rho within "
                f"r_u2u = {instance.r_u2u:.3f} m): d_safe is too large for these ranges"
            )
    else:
        rho = 0.0

    tour = solve_tsp(points=xy, time_limit=o.tsp_time_limit)
    order = list(tour.order)
    if start is not None:
        if not 0 <= start < K:
            raise PlanningError(f"ttp: no CP {start}")
        first = order.index(start)
        if dist[start] < rho and not np.all(dist < rho):
            raise PlanningError(
                f"ttp: the start CP {start} is {dist[start]:.3f} m from the BS, inside the near-BS radius "
                f"{rho:.3f} m; start at a CP outside it"
            )
    else:
        first = next((i for i, k in enumerate(order) if dist[k] >= rho), 0)
    order = order[first:] + order[:first]

    # 1. the collector's legs: hover at each CP, fly to the next
    legs: list[_Leg] = []
    for i, k in enumerate(order):
        p = xy[k]
        h = float(instance.cps[k].hover)
        legs.append(_Leg(h, p, p, cp=k, hover=h))
        q = xy[order[(i + 1) % K]]
        L = float(np.hypot(*(q - p)))
        if L > 0:
            # split at the near-BS circle so that every leg is inside or outside
            cuts = [0.0] + (_circle_params(p, q, rho) if rho > 0 else []) + [1.0]
            for s0, s1 in zip(cuts[:-1], cuts[1:]):
                legs.append(_Leg(L * (s1 - s0) / v, p + s0 * (q - p), p + s1 * (q - p)))

    def inside(leg: _Leg) -> bool:
        mid = 0.5 * (leg.p0 + leg.p1)
        return rho > 0 and float(np.hypot(*mid)) < rho * (1 - 1e-12)

    # 2. near-BS passages: runs of legs inside the disk
    wait = 0.0
    passages = 0
    flags = [inside(leg) for leg in legs]
    if all(flags):
        # the whole tour lies in the disk: one rigid formation for the mission
        w = np.array([rho, 0.0])
        for leg in legs:
            leg.rigid, leg.w0, leg.w1 = True, w, w
        passages = 1
        out_legs = legs
    else:
        out_legs = []
        i = 0
        n = len(legs)
        while i < n:
            if not flags[i]:
                out_legs.append(legs[i])
                i += 1
                continue
            j = i
            while j < n and flags[j]:
                j += 1
            run = legs[i:j]  # never wraps: the tour starts outside the disk
            i = j
            passages += 1
            A, B = run[0].p0.copy(), run[-1].p1.copy()
            A *= rho / float(np.hypot(*A))
            B *= rho / float(np.hypot(*B))
            # w turns from A to B along chords of at most TURN_STEP of the circle
            phi = math.atan2(A[0] * B[1] - A[1] * B[0], float(A @ B))
            n_ch = math.ceil(abs(phi) / TURN_STEP - 1e-12) if abs(phi) > 1e-12 else 0
            ring = [A] + [_rotate(A, phi * c / n_ch) for c in range(1, n_ch)] + [B] if n_ch else []
            turn: list[tuple[np.ndarray, np.ndarray]] = list(zip(ring[:-1], ring[1:]))
            # where to turn: the longest hover of the run, else at the exit B
            hovers = [r for r, leg in enumerate(run) if leg.cp is not None]
            at = max(hovers, key=lambda r: run[r].dur) if hovers else None
            w = A
            for r, leg in enumerate(run):
                if r == at and turn:
                    need = [(1 - f[0]) * float(np.hypot(*(b - a))) / v for a, b in turn]
                    for idx, ((a, b), dt) in enumerate(zip(turn, need)):
                        # only the first sub-leg starts the collection
                        out_legs.append(_Leg(dt, leg.p0, leg.p0, True, a, b,
                                             cp=leg.cp if idx == 0 else None, hover=leg.hover))
                    rest = leg.dur - sum(need)
                    wait += max(0.0, -rest)
                    if rest > 0:
                        out_legs.append(_Leg(rest, leg.p0, leg.p0, True, B, B))
                    w = B
                    continue
                leg.rigid, leg.w0, leg.w1 = True, w, w
                out_legs.append(leg)
            if at is None and turn:
                for a, b in turn:
                    dt = (1 - f[0]) * float(np.hypot(*(b - a))) / v
                    out_legs.append(_Leg(dt, B, B, True, a, b))
                    wait += dt
    legs = out_legs

    # 3. knots and positions
    times = [0.0]
    pts: list[list[np.ndarray]] = [[] for _ in range(M)]
    collect: list[Collection] = []

    def relay_pos(leg: _Leg, end: bool) -> list[np.ndarray]:
        p = leg.p1 if end else leg.p0
        if leg.rigid:
            w = leg.w1 if end else leg.w0
            return [p - (1 - fj) * w for fj in f]
        return [fj * p for fj in f]

    def put(leg: _Leg, end: bool) -> None:
        rp = relay_pos(leg, end)
        pts[col].append((leg.p1 if end else leg.p0) + bs)
        for r, m in enumerate(relays):
            pts[m].append(rp[r] + bs)

    put(legs[0], False)
    now = 0.0
    seen: set[int] = set()
    for leg in legs:
        if leg.cp is not None and leg.cp not in seen:
            seen.add(leg.cp)
            collect.append(Collection(col, leg.cp, now, now + leg.hover))
        if leg.dur <= 0:
            continue
        now += leg.dur
        times.append(now)
        put(leg, True)
    T = now
    if len(times) == 1:  # a single CP with zero hover: a one-knot plan of length 0
        times.append(0.0)
        for m in range(M):
            pts[m].append(pts[m][0])
    uavs = tuple(Trajectory(np.array(times), np.array(pts[m])) for m in range(M))
    plan = Plan(uavs=uavs, collect=tuple(collect), completion_time=T, method="ttp", assignment="joint")
    info = {
        "collector": col,
        "relays": relays,
        "tour": [int(k) for k in order],
        "tour_length": float(tour.length),
        "tour_lower_bound": float(tour.lower_bound),
        "tour_proven_optimal": bool(tour.proven_optimal),
        "spacing": used,
        "fractions": [float(x) for x in f],
        "near_bs_radius": float(rho),
        "near_bs_passages": int(passages),
        "wait_s": float(wait),
        "hover_total": float(instance.hover.sum()),
        "completion_time": float(T),
    }
    return plan, info


@register
class Ttp(PlannerMethod):
    """TTP as a method."""

    name = "ttp"
    summary = "TTP, the paper's traversal baseline: one UAV collects along a TSP tour, the others relay"
    options_type = TtpOptions

    def plan(self, instance: Instance, options: TtpOptions, progress: Progress):
        return plan_ttp(instance, options)
