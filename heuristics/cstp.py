"""CSTP, the paper's second comparison method (section IV; docs/model.md section 9).

    "CSTP uses multiple UAVs to collect data in different subregions through
    circular scanning. The CP serving sequence is determined by the angle
    between CP and BS, and CP with a small angle is collected first. When a UAV
    is collecting data at the CP, the other UAVs are hovering in their
    subregions with maintained connectivity."

The plan is a stage plan (docs/model.md section 6) with one stage per CP, in the
order of :func:`cstp_sequence`. At the stage of CP ``k`` its region owner ``m``
hovers at ``p_k``; every other UAV hovers at a position chosen so that the
relay chain BS - 0 - 1 - ... - (M-1) (:func:`~heuristics.base.chain_tree`) is
in range at that stage. Every stage being a chain in range, every transition
(the closing one included) has the chain in range at both ends, and by
Proposition 1 the backhaul holds in continuous time.

Placement of the idle UAVs. Regions are the paper's closed ones: region ``j``
is ``R_{j-1} <= ||x - q_0|| <= R_j``, ``R_j = r_u2b + j r_u2u``, ``R_{-1} = 0``.

- Order: the inner UAVs ``j = m-1, ..., 0`` (outwards in), then the outer ones
  ``j = m+1, ..., M-1``.
- Rule: the point nearest the UAV's position at the previous stage (so it
  stays put whenever its hop is still in range) within its region, within
  ``r_u2u`` of its chain neighbour towards the serving UAV (the BS link of
  UAV 0 is the region-0 disk itself), and at least ``d_safe`` from every UAV
  placed so far: :func:`~heuristics.geometry.closest_point`, exact. Any point
  of region ``j`` leaves room for the rest of the chain inside its regions
  (the ray placement below does it), so the greedy order does not paint
  itself into a corner.
- Slack: where it can, the placement keeps ``slack`` (default 0.1 m) inside
  every range and above ``d_safe``, the rings drawn in by multiples of it
  (:meth:`_Placer.band`) so that the room for the rest of the chain is kept;
  where that set is empty it uses the full ranges and rings.
- Start: with no previous position (the first stage of the first sweep), the
  ray placement: inner UAVs at ``p_k R_j / R_m`` on the ray to the CP (inside
  region ``j``, every hop within its range), outer UAVs on the ray of their
  inner neighbour just inside their region, at radius
  ``max(R_{j-1}, ||q_{j-1}|| + d_safe)``.
- Sweeps: the sequence is cyclic, so the sweep is repeated with the last
  stage's positions as the "previous" ones of the first stage (``passes``,
  default 3, stopping when nothing changes); the sweep with the smallest
  completion time is kept.
- Fallback: when a UAV's set is empty, which happens when UAV 0 serves a CP
  closer than ``r_u2b - r_u2u`` to the BS (UAV 1 cannot be in its ring and
  within ``r_u2u`` of it) and in similar corners, the region constraint of
  that UAV is dropped (it keeps its link, ``d_safe`` and ``||q_j|| <= R_j``);
  counted in ``info["relaxed"]``.

Separation mid-transition: distances of UAVs moving in step are convex in
time, but can dip below ``d_safe`` between two stages that keep it. Every
transition is checked exactly (closest approach of each pair). For a close
pair, an idle UAV of the pair is moved to another point of its set (its
position at the neighbouring stage, its ray placement, or one of a few points
of its set around its chain neighbour) chosen to leave the fewest close pairs
and then the shortest flights (``info["separation_fixes"]``). A transition
that still has a close pair, which happens when the chain must swing around
the BS (a BS amid the CPs), is split by motion-only stages (docs/model.md section
6 allows them): the next server is put midway in angle about the BS, the
others around it, halving again up to ``via_depth`` times
(``info["via_stages"]``). A sweep that cannot be made safe is discarded; if
every sweep is, the method raises :class:`~heuristics.base.PlanningError`.
None of this is needed on the paper's scenario.

Completion time: the total hover (one CP at a time) plus, for every
transition, the longest flight of any UAV over ``v_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from heuristics.base import PlannerMethod, PlanningError, chain_tree
from heuristics.geometry import Annulus, closest_point
from seamless.instance import Instance
from seamless.method import Options, Progress, option, register
from seamless.plan import Stage, StagePlan

__all__ = ["CstpOptions", "Cstp", "plan_cstp", "cstp_sequence", "ANGLE_TIE", "RANGE_SLACK"]

ANGLE_TIE = 1e-9  # rad; angles closer than this count as equal
_SEP_TOL = 1e-6  # m; slack kept above d_safe by the planner itself
RANGE_SLACK = 0.1  # m; kept inside the ranges where possible, so that links are not exactly at range


def cstp_sequence(instance: Instance) -> list[int]:
    """All CPs in increasing angle about the BS.

    The angle is ``atan2(y - y_B, x - x_B)`` taken in ``[0, 2 pi)``,
    counter-clockwise from the ``+x`` axis. Angles within :data:`ANGLE_TIE` of
    the previous one in sorted order are a tie, broken by the distance from the
    BS (nearer first: the scan runs outwards along a ray), then by CP index.
    """
    bs = np.asarray(instance.bs, dtype=float)
    d = instance.cp_xy - bs
    ang = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * math.pi)
    ang = np.where(ang >= 2 * math.pi - ANGLE_TIE, 0.0, ang)
    dist = np.hypot(d[:, 0], d[:, 1])
    by_angle = sorted(range(len(ang)), key=lambda k: (ang[k], k))
    # group ties, then order each group by distance and index
    groups: list[list[int]] = []
    for k in by_angle:
        if groups and ang[k] - ang[groups[-1][-1]] <= ANGLE_TIE:
            groups[-1].append(k)
        else:
            groups.append([k])
    return [k for g in groups for k in sorted(g, key=lambda k: (dist[k], k))]


class _Placer:
    """Positions of the idle UAVs around one UAV fixed at one point."""

    def __init__(self, instance: Instance, slack: float = 0.0) -> None:
        self.inst = instance
        self.slack = slack
        self.M = instance.num_uavs
        self.bs = np.asarray(instance.bs, dtype=float)
        self.R = [instance.r_u2b + j * instance.r_u2u for j in range(self.M)]
        self.relaxed = 0

    def band(self, j: int, slack: float) -> tuple[float, float]:
        """Radii allowed to idle UAV ``j``: its closed ring, drawn in by multiples of ``slack``.

        With ``[R_{j-1} + (M - j) slack, R_j - (j + 1) slack]`` (``0`` inside
        for ``j = 0``), hops of ``r_u2u - slack`` reach from one band's edge to
        the next both inwards and outwards, so every band leaves room for the
        rest of the chain, as the closed rings do with hops of ``r_u2u``.
        """
        lo = 0.0 if j == 0 else self.R[j - 1] + (self.M - j) * slack
        return lo, self.R[j] - (j + 1) * slack

    def sets(self, j: int, q: dict[int, np.ndarray], link: int, with_region: bool = True,
             slack: float = 0.0) -> list[Annulus]:
        """The annuli idle UAV ``j`` must lie in, given the UAVs ``q`` placed so far."""
        inst = self.inst
        sep = inst.d_safe + _SEP_TOL + (slack if inst.d_safe > 0 else 0.0)
        out = [Annulus(tuple(q[link]), sep, inst.r_u2u - slack)]
        lo, hi = self.band(j, slack)
        out.append(Annulus(tuple(self.bs), lo if with_region else 0.0, hi))
        if inst.d_safe > 0:
            out += [Annulus(tuple(p), sep, math.inf) for i, p in q.items() if i != link]
        return out

    def default(self, j: int, m: int, q: dict[int, np.ndarray], p: np.ndarray) -> np.ndarray:
        """The ray placement of idle UAV ``j`` around UAV ``m`` at ``p`` (module docstring)."""
        v = p - self.bs
        d = float(np.hypot(*v))
        u = v / d if d > 0 else np.array([1.0, 0.0])
        if j < m:
            return self.bs + v * (self.R[j] / self.R[m])
        prev = q[j - 1] - self.bs
        r_prev = float(np.hypot(*prev))
        u = prev / r_prev if r_prev > 0 else u
        return self.bs + u * max(self.R[j - 1], r_prev + self.inst.d_safe + 2 * _SEP_TOL)

    def place(self, j: int, m: int, q: dict[int, np.ndarray], p: np.ndarray,
              target: np.ndarray | None) -> np.ndarray:
        """The point nearest ``target`` (default: the ray placement) where idle UAV ``j`` may be."""
        link = j + 1 if j < m else j - 1
        if target is None:
            target = self.default(j, m, q, p)
        for with_region in (True, False):
            for slack in (self.slack, 0.0):
                x = closest_point(target, self.sets(j, q, link, with_region, slack))
                if x is not None:
                    self.relaxed += not with_region
                    return x
        raise PlanningError(
            f"cstp: no position for idle UAV {j} while UAV {m} is at {p.tolist()}: "
            f"the link to UAV {link} and d_safe cannot both be kept"
        )

    def configure(self, m: int, p: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
        """Every UAV's position with UAV ``m`` at ``p``: inner UAVs outwards in, then outer ones."""
        q: dict[int, np.ndarray] = {m: np.asarray(p, dtype=float)}
        for j in list(range(m - 1, -1, -1)) + list(range(m + 1, self.M)):
            q[j] = self.place(j, m, q, q[m], None if prev is None else prev[j])
        return np.array([q[j] for j in range(self.M)])

    def stage(self, k: int, prev: np.ndarray | None) -> np.ndarray:
        """Every UAV's position at the stage serving CP ``k``."""
        return self.configure(self.inst.cps[k].uav, np.asarray(self.inst.cps[k].xy, dtype=float), prev)

    def candidates(self, j: int, m: int, xy: np.ndarray) -> list[np.ndarray]:
        """Other positions of idle UAV ``j`` at the stage ``xy`` anchored by UAV ``m``."""
        q = {i: xy[i] for i in range(self.M) if i != j}
        link = j + 1 if j < m else j - 1
        out = []
        targets = [self.default(j, m, {**q, j: xy[j]}, xy[m])] + [
            xy[link] + self.inst.r_u2u * np.array([math.cos(a), math.sin(a)])
            for a in np.linspace(0, 2 * math.pi, 24, endpoint=False)
        ]
        for with_region in (True, False):
            sets = self.sets(j, q, link, with_region)
            for target in targets:
                x = closest_point(target, sets)
                if x is not None:
                    out.append(x)
        return out

    def ok(self, m: int, p: np.ndarray, xy: np.ndarray) -> bool:
        """The chain in range, ``d_safe`` kept and UAV ``m`` at ``p``, at one stage."""
        inst = self.inst
        if float(np.hypot(*(xy[0] - self.bs))) > inst.r_u2b + 1e-6:
            return False
        for j in range(1, self.M):
            if float(np.hypot(*(xy[j] - xy[j - 1]))) > inst.r_u2u + 1e-6:
                return False
        for i in range(self.M):
            for j in range(i + 1, self.M):
                if float(np.hypot(*(xy[i] - xy[j]))) < inst.d_safe:
                    return False
        return bool(np.allclose(xy[m], p, atol=1e-9, rtol=0))


def _closest_approach(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> float:
    """Smallest distance of two points moving linearly in step from ``a0, b0`` to ``a1, b1``."""
    w0 = a0 - b0
    dw = (a1 - b1) - w0
    A = float(dw @ dw)
    s = 0.0 if A == 0 else min(1.0, max(0.0, -float(w0 @ dw) / A))
    return float(np.hypot(*(w0 + s * dw)))


def _bad_pairs(X: np.ndarray, Y: np.ndarray, d_safe: float) -> list[tuple[int, int, float]]:
    """Pairs of UAVs closer than ``d_safe`` at some instant of the transition ``X -> Y``."""
    if d_safe <= 0:
        return []
    M = len(X)
    out = []
    for i in range(M):
        for j in range(i + 1, M):
            c = _closest_approach(X[i], Y[i], X[j], Y[j])
            if c < d_safe + _SEP_TOL / 2:
                out.append((i, j, c))
    return out


def _sweep(placer: _Placer, seq: list[int], prev: np.ndarray | None) -> list[np.ndarray]:
    xs = []
    for k in seq:
        prev = placer.stage(k, prev)
        xs.append(prev)
    return xs


def _repair(placer: _Placer, seq: list[int], xs: list[np.ndarray], max_rounds: int = 20) -> int:
    """Move single idle UAVs so that fewer pairs come within ``d_safe`` mid-transition.

    For a transition with a close pair, an idle UAV of the pair is moved, at
    the arrival stage or else at the departure stage, to the candidate (its
    position at the neighbouring stages, its ray placement, points of its set
    around its chain neighbour) that leaves the fewest close pairs in the two
    transitions it takes part in, and among those the shortest flights.
    Returns the number of moves made; close pairs may remain.
    """
    inst = placer.inst
    S = len(seq)
    if inst.d_safe <= 0 or inst.num_uavs < 2 or S < 2:
        return 0
    fixes = 0

    def bad(a: np.ndarray, b: np.ndarray) -> int:
        return len(_bad_pairs(a, b, inst.d_safe))

    for _ in range(max_rounds):
        changed = False
        for s in range(S):
            t = (s + 1) % S
            pairs = _bad_pairs(xs[s], xs[t], inst.d_safe)
            if not pairs:
                continue
            i, j, _ = pairs[0]
            for st in (t, s):
                k = seq[st]
                m = inst.cps[k].uav
                p = np.asarray(inst.cps[k].xy, dtype=float)
                lo, hi = xs[(st - 1) % S], xs[(st + 1) % S]
                before = bad(lo, xs[st]) + bad(xs[st], hi)
                best, best_key = None, None
                for u in (i, j):
                    if u == m:
                        continue
                    for x in [lo[u], hi[u]] + placer.candidates(u, m, xs[st]):
                        trial = xs[st].copy()
                        trial[u] = x
                        if not placer.ok(m, p, trial):
                            continue
                        move = max(np.hypot(*(trial - lo).T)) + max(np.hypot(*(hi - trial).T))
                        key = (bad(lo, trial) + bad(trial, hi), float(move))
                        if best_key is None or key < best_key:
                            best, best_key = trial, key
                if best is not None and best_key[0] < before:
                    xs[st] = best
                    fixes += 1
                    changed = True
                    break
        if not changed:
            break
    return fixes


def _rotate(v: np.ndarray, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _via(placer: _Placer, X: np.ndarray, Y: np.ndarray, m: int, depth: int) -> list[np.ndarray]:
    """Motion-only stages between ``X`` and ``Y`` that keep ``d_safe`` throughout.

    UAV ``m`` (the next stage's server) is put midway in angle about the BS
    (and in radius) between its two positions, the others placed around it
    nearest their positions in ``X``; each half is split again while it still
    has a close pair, at most ``depth`` times.
    """
    d_safe = placer.inst.d_safe
    if not _bad_pairs(X, Y, d_safe):
        return []
    if depth == 0:
        i, j, c = _bad_pairs(X, Y, d_safe)[0]
        raise PlanningError(f"UAVs {i} and {j} pass {c:.3f} m apart (< d_safe {d_safe})")
    a, b = X[m] - placer.bs, Y[m] - placer.bs
    ra, rb = float(np.hypot(*a)), float(np.hypot(*b))
    if ra == 0 or rb == 0:
        mid = 0.5 * (a + b)
    else:
        phi = math.atan2(a[0] * b[1] - a[1] * b[0], float(a @ b))
        mid = _rotate(a / ra, phi / 2) * (0.5 * (ra + rb))
    Z = placer.configure(m, placer.bs + mid, X)
    return _via(placer, X, Z, m, depth - 1) + [Z] + _via(placer, Z, Y, m, depth - 1)


@dataclass(frozen=True)
class CstpOptions(Options):
    """Options of CSTP."""

    passes: int = option(3, "sweeps over the cyclic sequence; the best is kept", low=1)
    slack: float = option(RANGE_SLACK, "metres kept inside every range and above d_safe where the placement "
                          "allows it", low=0)
    via_depth: int = option(4, "how many times a transition that breaks d_safe may be halved by motion-only "
                            "stages", low=0)


def plan_cstp(instance: Instance, options: CstpOptions | None = None, /,
              **overrides: Any) -> tuple[StagePlan, dict[str, Any]]:
    """Plan CSTP: one CP at a time in angular order, each by its region owner.

    Parameters
    ----------
    instance
        The CP instance.
    options, overrides
        :class:`CstpOptions`:
    passes
        Sweeps over the cyclic sequence (the first starting from the ray
        placement, each next from the last stage of the one before); the best
        is kept.
    slack
        Metres kept inside every range and above ``d_safe`` where the
        placement allows it (a placement that needs the full range still gets
        it).
    via_depth
        How many times a transition that breaks ``d_safe`` may be halved by
        motion-only stages (0: never insert them).

    Returns
    -------
    (StagePlan, info)
        One stage per CP, each with ``chain_tree(M)`` (plus motion-only stages
        where a transition needs them, ``info["via_stages"]``, never on the
        paper's scenario); ``info`` has the sequence, the pass kept, the
        completion time of every pass, the number of relaxed placements and of
        separation fixes.

    Raises
    ------
    PlanningError
        When no sweep yields a plan that keeps ``d_safe`` in every transition.
    """
    o = CstpOptions.build(options, **overrides)
    passes, slack, via_depth = o.passes, o.slack, o.via_depth
    K, M = instance.num_cps, instance.num_uavs
    if K == 0:
        raise PlanningError("cstp: the instance has no CP")
    seq = cstp_sequence(instance)
    placer = _Placer(instance, slack)
    tree = chain_tree(M)
    best = None
    history: list[float | None] = []
    failures: list[str] = []
    prev = None
    last_xs = None
    for p in range(passes):
        placer.relaxed = 0
        xs = _sweep(placer, seq, prev)
        relaxed = placer.relaxed
        fixes = _repair(placer, seq, xs)
        stages: list[Stage] = []
        vias = 0
        try:
            for s, k in enumerate(seq):
                stages.append(Stage(xy=xs[s], serve=((instance.cps[k].uav, k),), tree=tree))
                t = (s + 1) % len(seq)
                extra = _via(placer, xs[s], xs[t], instance.cps[seq[t]].uav, via_depth)
                stages.extend(Stage(xy=z, serve=(), tree=tree) for z in extra)
                vias += len(extra)
        except PlanningError as exc:  # this sweep cannot be repaired; the next one starts elsewhere
            failures.append(f"pass {p}, transition {s} -> {t}: {exc}")
            history.append(None)
        else:
            plan = StagePlan(stages=tuple(stages), method="cstp", assignment="region")
            T = plan.completion_time(instance)
            history.append(T)
            if best is None or T < best[0] - 1e-9:
                best = (T, p, plan, relaxed, fixes, vias)
        if last_xs is not None and all(np.allclose(a, b, atol=1e-9) for a, b in zip(xs, last_xs)):
            break
        last_xs = xs
        prev = xs[-1]
    if best is None:
        raise PlanningError("cstp: no sweep keeps d_safe in every transition; " + "; ".join(failures))
    T, p, plan, relaxed, fixes, vias = best
    hover = float(instance.hover.sum())
    moves = 0
    S = len(plan.stages)
    for s in range(S):
        a, b = plan.stages[s].xy, plan.stages[(s + 1) % S].xy
        nxt = plan.stages[(s + 1) % S].serve
        movers = {j for j in range(M) if float(np.hypot(*(b[j] - a[j]))) > 1e-9}
        moves += len(movers - {m for m, _ in nxt})
    info = {
        "sequence": [int(k) for k in seq],
        "owners": [int(instance.cps[k].uav) for k in seq],
        "pass_kept": int(p),
        "pass_times": [None if x is None else float(x) for x in history],
        "pass_failures": failures,
        "relaxed": int(relaxed),
        "separation_fixes": int(fixes),
        "via_stages": int(vias),
        "idle_moves": int(moves),
        "hover_total": hover,
        "flight_time": float(T - hover),
        "completion_time": float(T),
    }
    return plan, info


@register
class Cstp(PlannerMethod):
    """CSTP as a method."""

    name = "cstp"
    summary = "CSTP, the paper's cluster-sequence baseline: one CP at a time in angular order"
    options_type = CstpOptions
    makes_stage_plan = True

    def plan(self, instance: Instance, options: CstpOptions, progress: Progress):
        return plan_cstp(instance, options)
