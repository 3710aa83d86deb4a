"""The verifier: the one judge of every plan in the project (docs/model.md section 5).

A plan is feasible when, with tolerances of ``DIST_TOL`` on every distance and
``TIME_TOL`` on every time,

1. **speed**: every segment is no longer than ``v_max`` times its duration;
2. **data**: every CP is collected for its hover time in total, by one UAV
   only (its owner under ``"region"`` assignment), which stays at the CP
   throughout each interval; a UAV collects one CP at a time;
3. **backhaul**: at every instant of ``[0, T]`` the graph on the BS and the
   UAVs, with an edge wherever a pair is within its range, is connected;
4. **separation**: at every instant any two UAVs are ``d_safe`` apart;

and the trajectories are well timed (start at 0, never go back in time, end
together at the claimed completion time) and closed (eq. 16).

Conditions 3 and 4 are checked in continuous time, exactly. Between the merged
knots of all trajectories every UAV moves linearly, so on such a *piece* the
squared distance of any pair is a convex quadratic in time. A link therefore
holds on one closed sub-interval of the piece, whose ends are the roots of that
quadratic at the range; between consecutive roots (the *link events*) the edge
set is constant, and connectivity is decided once per sub-interval. The closest
approach of a pair on a piece is the vertex of its quadratic. No sampling is
involved.

Margins are the smallest slack over the mission: ``u2b`` (``u2u``) is the
largest amount by which ``r_u2b`` (``r_u2u``) alone could shrink with the
backhaul still unbroken at every instant (negative: how much it would have to
grow), found by bisection on the exact connectivity check to ``DIST_TOL``;
``d_safe`` is the closest approach of any two UAVs minus ``d_safe``; ``speed``
is ``v_max`` minus the fastest segment speed; ``data`` is the smallest surplus
of collected over required time.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from seamless.instance import Instance
from seamless.limits import DIST_TOL, TIME_TOL
from seamless.plan import Plan, StagePlan, union_length

__all__ = ["DIST_TOL", "TIME_TOL", "Violation", "Margins", "Report", "verify", "fixed"]

#: Most halvings of the margin bisection. From the widest bracket the supported
#: sizes allow (seamless.limits: under 4e8 m) to DIST_TOL / 4 takes 41; the
#: bound matters only for plans made in a program beyond those sizes.
MAX_BISECTIONS = 200


def fixed(x: float, digits: int = 3) -> str:
    """``x`` with ``digits`` decimals, never as ``-0.000``: a value that rounds to
    zero is within the tolerances, and a minus sign would read as a violation."""
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


@dataclass(frozen=True)
class Violation:
    """One broken condition.

    Attributes
    ----------
    kind
        ``speed``, ``data``, ``position``, ``owner``, ``shared``, ``overlap``,
        ``window``, ``backhaul``, ``separation``, ``closure`` or ``timing``.
    t
        When it happens (s): the start of a broken interval, or the instant of
        closest approach for ``separation``.
    uavs
        The UAVs involved (for ``backhaul``, those cut off from the BS).
    amount
        How badly, in the unit of the condition: metres for ``speed`` (excess
        length), ``position``, ``separation`` (shortfall below ``d_safe``),
        ``backhaul`` (by how much the best spanning tree exceeds its ranges),
        ``closure``; seconds for ``data``, ``overlap``, ``window``, ``timing``;
        1 for ``owner`` and ``shared``.
    detail
        A sentence for people.
    t_end
        End of the broken interval, where it has one.
    cp
        The CP involved, where there is one.
    """

    kind: str
    t: float
    uavs: tuple[int, ...]
    amount: float
    detail: str
    t_end: float | None = None
    cp: int | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["uavs"] = list(self.uavs)
        return d


@dataclass(frozen=True)
class Margins:
    """Smallest slack of every condition over the mission (module docstring).

    ``None`` where the condition does not apply (no UAV pair for ``d_safe``,
    no CP for ``data``, a range the backhaul never needs).
    """

    u2b: float | None
    u2u: float | None
    d_safe: float | None
    speed: float | None
    data: float | None


@dataclass(frozen=True)
class Report:
    """The verdict on a plan."""

    feasible: bool
    completion_time: float
    violations: tuple[Violation, ...]
    margins: Margins
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "feasible": self.feasible,
            "completion_time": self.completion_time,
            "violations": [v.to_dict() for v in self.violations],
            "margins": asdict(self.margins),
            "notes": list(self.notes),
        }

    def summary(self) -> str:
        """A few lines for people."""
        head = "feasible" if self.feasible else f"INFEASIBLE ({len(self.violations)} violations)"
        lines = [f"{head}; completion time {fixed(self.completion_time)} s"]
        for v in self.violations:
            lines.append(f"  {v.kind} at t={fixed(v.t)} s, UAVs {list(v.uavs)}, amount {v.amount:.6g}: {v.detail}")
        m = self.margins
        fmt = lambda x: "n/a" if x is None else fixed(x)  # noqa: E731
        lines.append(
            f"  margins: r_u2b {fmt(m.u2b)} m, r_u2u {fmt(m.u2u)} m, d_safe {fmt(m.d_safe)} m, "
            f"speed {fmt(m.speed)} m/s, data {fmt(m.data)} s"
        )
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


# ---------------------------------------------------------------------------
def verify(instance: Instance, plan: Plan | StagePlan) -> Report:
    """Judge ``plan`` on ``instance`` against docs/model.md section 5.

    A stage plan is converted to its timed plan first; its declared trees are
    checked as well, and a tree that is not a spanning tree in range at both
    ends of its transition is reported in ``notes`` (the verdict rests on the
    continuous-time check alone).
    """
    notes: list[str] = []
    if isinstance(plan, StagePlan):
        notes.extend(_check_trees(instance, plan))
        plan = plan.to_plan(instance)
    violations: list[Violation] = []
    T = max(float(tr.t[-1]) for tr in plan.uavs)
    timing_ok = _check_timing(plan, T, violations)
    _check_closure(plan, violations)
    speed_margin = _check_speed(instance, plan, violations)
    data_margin = _check_data(instance, plan, T, violations)
    u2b = u2u = sep = None
    if timing_ok:
        pieces = _Pieces(instance, plan)
        _check_backhaul(pieces, violations)
        sep = _check_separation(pieces, violations)
        u2b, u2u = pieces.range_margins()
    else:
        notes.append("trajectories go back in time: backhaul and separation were not checked")
    violations.sort(key=lambda v: (v.t, v.kind))
    return Report(
        feasible=not violations,
        completion_time=T,
        violations=tuple(violations),
        margins=Margins(u2b=u2b, u2u=u2u, d_safe=sep, speed=speed_margin, data=data_margin),
        notes=tuple(notes),
    )


# -- timing, closure, speed -------------------------------------------------
def _check_timing(plan: Plan, T: float, out: list[Violation]) -> bool:
    ok = True
    for m, tr in enumerate(plan.uavs):
        if abs(tr.t[0]) > TIME_TOL:
            out.append(Violation("timing", float(tr.t[0]), (m,), abs(float(tr.t[0])), "trajectory does not start at t = 0"))
        back = np.flatnonzero(np.diff(tr.t) < -TIME_TOL)
        for i in back:
            ok = False
            out.append(
                Violation("timing", float(tr.t[i]), (m,), float(tr.t[i] - tr.t[i + 1]), f"knot {i + 1} goes back in time")
            )
        if T - tr.t[-1] > TIME_TOL:
            out.append(
                Violation("timing", float(tr.t[-1]), (m,), float(T - tr.t[-1]), f"trajectory ends before the others (T = {T:.6f} s)")
            )
    if abs(plan.completion_time - T) > TIME_TOL:
        out.append(
            Violation(
                "timing", T, (), abs(plan.completion_time - T),
                f"claimed completion time {plan.completion_time:.6f} s, trajectories end at {T:.6f} s",
            )
        )
    return ok


def _check_closure(plan: Plan, out: list[Violation]) -> None:
    for m, tr in enumerate(plan.uavs):
        gap = float(np.linalg.norm(tr.xy[-1] - tr.xy[0]))
        if gap > DIST_TOL:
            out.append(Violation("closure", float(tr.t[-1]), (m,), gap, "does not return to its start (eq. 16)"))


def _check_speed(instance: Instance, plan: Plan, out: list[Violation]) -> float | None:
    worst = None
    for m, tr in enumerate(plan.uavs):
        if len(tr.t) < 2:
            continue
        dt = np.diff(tr.t)
        length = np.linalg.norm(np.diff(tr.xy, axis=0), axis=1)
        excess = length - instance.v_max * np.maximum(dt, 0.0)
        for i in np.flatnonzero(excess > DIST_TOL):
            out.append(
                Violation(
                    "speed", float(tr.t[i]), (m,), float(excess[i]),
                    f"segment {i} is {length[i]:.3f} m in {dt[i]:.6f} s (v_max = {instance.v_max} m/s)",
                    t_end=float(tr.t[i + 1]),
                )
            )
        moving = dt > TIME_TOL
        if moving.any():
            slack = instance.v_max - float(np.max(length[moving] / dt[moving]))
            worst = slack if worst is None else min(worst, slack)
    return worst


# -- data -------------------------------------------------------------------
def _check_data(instance: Instance, plan: Plan, T: float, out: list[Violation]) -> float | None:
    spans: dict[int, list[tuple[float, float]]] = defaultdict(list)
    by_cp: dict[int, set[int]] = defaultdict(set)
    for c in plan.collect:
        cp = instance.cps[c.cp]
        by_cp[c.cp].add(c.uav)
        if c.start < -TIME_TOL or c.end > T + TIME_TOL:
            out.append(
                Violation(
                    "window", c.start, (c.uav,), max(-c.start, c.end - T, 0.0),
                    f"collection [{c.start:.6f}, {c.end:.6f}] s lies outside [0, {T:.6f}] s",
                    t_end=c.end, cp=c.cp,
                )
            )
        if plan.assignment == "region" and c.uav != cp.uav:
            out.append(
                Violation("owner", c.start, (c.uav,), 1.0, f"CP {c.cp} belongs to UAV {cp.uav}", t_end=c.end, cp=c.cp)
            )
        away = _max_distance_during(plan.uavs[c.uav], c.start, c.end, np.asarray(cp.xy))
        if away > DIST_TOL:
            out.append(
                Violation(
                    "position", c.start, (c.uav,), away,
                    f"up to {away:.3f} m from CP {c.cp} while collecting", t_end=c.end, cp=c.cp,
                )
            )
        spans[c.cp].append((max(c.start, 0.0), min(c.end, T)))
    for k, uavs in by_cp.items():
        if len(uavs) > 1:
            out.append(Violation("shared", 0.0, tuple(sorted(uavs)), 1.0, f"CP {k} is collected by more than one UAV", cp=k))
    per_uav: dict[int, list] = defaultdict(list)
    for c in plan.collect:
        per_uav[c.uav].append(c)
    for m, items in per_uav.items():
        items.sort(key=lambda c: c.start)
        for i, a in enumerate(items):
            for b in items[i + 1 :]:
                if b.start >= a.end - TIME_TOL:
                    break
                if b.cp != a.cp:
                    overlap = min(a.end, b.end) - b.start
                    out.append(
                        Violation(
                            "overlap", b.start, (m,), overlap,
                            f"collects CPs {a.cp} and {b.cp} at once", t_end=min(a.end, b.end), cp=b.cp,
                        )
                    )
    margin = None
    for k, cp in enumerate(instance.cps):
        got = union_length(spans.get(k, []))
        surplus = got - cp.hover
        margin = surplus if margin is None else min(margin, surplus)
        if surplus < -TIME_TOL:
            owner = tuple(sorted(by_cp.get(k, ()))) or (cp.uav,)
            out.append(
                Violation("data", 0.0, owner, -surplus, f"CP {k} collected for {got:.6f} s of {cp.hover:.6f} s", cp=k)
            )
    return margin


def _max_distance_during(tr, start: float, end: float, p: np.ndarray) -> float:
    """Largest distance from ``p`` while on ``[start, end]``.

    Distance to a fixed point is convex along a linear segment, so the
    maximum is at the interval's ends or at a knot inside it.
    """
    pts = [tr.position(start), tr.position(end)]
    inside = (tr.t >= start) & (tr.t <= end)
    pts.extend(tr.xy[inside])
    return float(max(np.linalg.norm(q - p) for q in pts))


# -- continuous-time geometry ------------------------------------------------
class _Pieces:
    """The mission cut at the merged knots, with node positions at each end.

    Node 0 is the BS, node ``m + 1`` UAV ``m``. Pieces of zero length are
    dropped: a UAV that jumps there is caught by the speed check.
    """

    def __init__(self, instance: Instance, plan: Plan) -> None:
        self.instance = instance
        M = instance.num_uavs
        knots = np.unique(np.concatenate([tr.t for tr in plan.uavs]))
        self.t0: list[float] = []
        self.t1: list[float] = []
        self.p0: list[np.ndarray] = []  # (M+1, 2) at piece start
        self.p1: list[np.ndarray] = []
        bs = np.asarray(instance.bs, dtype=float)
        if len(knots) == 1:
            pos = np.vstack([bs] + [tr.xy[0] for tr in plan.uavs])
            self._add(float(knots[0]), float(knots[0]), pos, pos)
        for a, b in zip(knots[:-1], knots[1:]):
            mid = 0.5 * (a + b)
            pa, pb = [bs], [bs]
            for tr in plan.uavs:
                i = int(np.searchsorted(tr.t, mid, side="right")) - 1
                if i < 0 or i >= len(tr.t) - 1:  # outside this UAV's times: it stays put
                    q = tr.xy[0] if i < 0 else tr.xy[-1]
                    pa.append(q)
                    pb.append(q)
                    continue
                ta, tb = tr.t[i], tr.t[i + 1]
                w = lambda t: (t - ta) / (tb - ta)  # noqa: E731
                pa.append(tr.xy[i] + w(a) * (tr.xy[i + 1] - tr.xy[i]))
                pb.append(tr.xy[i] + w(b) * (tr.xy[i + 1] - tr.xy[i]))
            self._add(float(a), float(b), np.vstack(pa), np.vstack(pb))
        iu, ju = np.triu_indices(M + 1, k=1)
        self.pairs = np.stack([iu, ju], axis=1)
        self.is_bs = iu == 0

    def _add(self, a, b, pa, pb) -> None:
        self.t0.append(a)
        self.t1.append(b)
        self.p0.append(pa)
        self.p1.append(pb)

    def quadratics(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """``A s^2 + B s + C`` = squared distance of every pair, ``s`` in ``[0, L]``."""
        L = self.t1[n] - self.t0[n]
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        d0 = self.p0[n][j] - self.p0[n][i]
        d1 = self.p1[n][j] - self.p1[n][i]
        dv = (d1 - d0) / L if L > 0 else np.zeros_like(d0)
        A = np.einsum("ij,ij->i", dv, dv)
        B = 2.0 * np.einsum("ij,ij->i", d0, dv)
        C = np.einsum("ij,ij->i", d0, d0)
        return A, B, C, L

    def ranges(self, du2b: float = 0.0, du2u: float = 0.0) -> np.ndarray:
        inst = self.instance
        return np.where(self.is_bs, inst.r_u2b - du2b, inst.r_u2u - du2u) + DIST_TOL

    def broken(self, r: np.ndarray, first_only: bool = False) -> list[tuple[float, float, np.ndarray]]:
        """Sub-intervals where the graph with ranges ``r`` is disconnected.

        Returns ``(start, end, midpoint positions)`` for each maximal
        disconnected sub-interval of a piece (a zero-length one where the
        mission is an instant).
        """
        out = []
        for n in range(len(self.t0)):
            A, B, C, L = self.quadratics(n)
            s = _roots(A, B, C - r * r)
            cuts = np.unique(np.concatenate([[0.0, L], s[(s > 0.0) & (s < L)]]))
            spans = list(zip(cuts[:-1], cuts[1:])) if L > 0 else [(0.0, 0.0)]
            for a, b in spans:
                mid = 0.5 * (a + b)
                d2 = A * mid * mid + B * mid + C
                if not _connected(self.instance.num_uavs, self.pairs, d2 <= r * r):
                    t0 = self.t0[n]
                    pos = self.p0[n] + (mid / L if L > 0 else 0.0) * (self.p1[n] - self.p0[n])
                    if out and abs(out[-1][1] - (t0 + a)) <= TIME_TOL:
                        out[-1] = (out[-1][0], t0 + b, out[-1][2])
                    else:
                        out.append((t0 + a, t0 + b, pos))
                    if first_only:
                        return out
        return out

    def range_margins(self) -> tuple[float | None, float | None]:
        """Largest shrink of ``r_u2b``, then of ``r_u2u``, that keeps the backhaul."""
        inst = self.instance
        scale = max(inst.r_u2b, inst.r_u2u) + max(
            float(np.max(np.linalg.norm(p - p[0], axis=1))) for p in self.p0 + self.p1
        )
        u2b = self._bisect(lambda d: self.ranges(du2b=d), inst.r_u2b, scale)
        u2u = None if inst.num_uavs < 2 else self._bisect(lambda d: self.ranges(du2u=d), inst.r_u2u, scale)
        return u2b, u2u

    def _bisect(self, ranges_for, r: float, scale: float) -> float | None:
        ok = lambda d: not self.broken(ranges_for(d), first_only=True)  # noqa: E731
        if ok(r):  # the range could vanish without harm: it is never needed
            return None
        lo, hi = (0.0, r) if ok(0.0) else (-scale, 0.0)
        if not ok(lo):
            return None  # this range alone cannot restore the backhaul
        for _ in range(MAX_BISECTIONS):  # bounded: at a huge scale the step may be below one ulp
            mid = 0.5 * (lo + hi)
            if hi - lo <= DIST_TOL / 4 or not lo < mid < hi:
                break
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        return lo


def _roots(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Real roots of every ``A s^2 + B s + C`` (``A >= 0``), numerically stable."""
    lin = A <= 1e-18
    disc = B * B - 4.0 * A * C
    quad = ~lin & (disc >= 0)
    q = -0.5 * (B + np.copysign(np.sqrt(np.where(quad, disc, 0.0)), B))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r1 = np.where(quad, q / np.where(quad, A, 1.0), np.nan)
        r2 = np.where(quad & (q != 0), C / np.where(q != 0, q, 1.0), np.nan)
        r3 = np.where(lin & (np.abs(B) > 1e-18), -C / np.where(np.abs(B) > 1e-18, B, 1.0), np.nan)
    roots = np.concatenate([r1, r2, r3])
    return roots[np.isfinite(roots)]


def _connected(M: int, pairs: np.ndarray, on: np.ndarray) -> bool:
    return not _cut_off(M, pairs, on)


def _cut_off(M: int, pairs: np.ndarray, on: np.ndarray) -> list[int]:
    """UAVs (0-based) not reachable from the BS over the edges that are ``on``."""
    adj = [[] for _ in range(M + 1)]
    for (i, j), e in zip(pairs, on):
        if e:
            adj[i].append(j)
            adj[j].append(i)
    seen = {0}
    stack = [0]
    while stack:
        for v in adj[stack.pop()]:
            if v not in seen:
                seen.add(v)
                stack.append(v)
    return [v - 1 for v in range(1, M + 1) if v not in seen]


def _bottleneck_excess(pos: np.ndarray, pairs: np.ndarray, r: np.ndarray) -> float:
    """Smallest ``x`` such that the edges with ``d - r <= x`` connect every node."""
    i, j = pairs[:, 0], pairs[:, 1]
    w = np.linalg.norm(pos[j] - pos[i], axis=1) - r
    n = len(pos)
    W = np.full((n, n), np.inf)
    W[i, j] = w
    W[j, i] = w
    inside = np.zeros(n, bool)
    inside[0] = True
    best = W[0].copy()
    worst = -np.inf
    for _ in range(n - 1):
        cand = np.where(inside, np.inf, best)
        v = int(np.argmin(cand))
        worst = max(worst, float(cand[v]))
        inside[v] = True
        best = np.minimum(best, W[v])
    return worst


def _check_backhaul(pieces: _Pieces, out: list[Violation]) -> None:
    r = pieces.ranges()
    M = pieces.instance.num_uavs
    for a, b, pos in pieces.broken(r):
        i, j = pieces.pairs[:, 0], pieces.pairs[:, 1]
        on = np.linalg.norm(pos[j] - pos[i], axis=1) <= r
        cut = tuple(_cut_off(M, pieces.pairs, on))
        excess = _bottleneck_excess(pos, pieces.pairs, r - DIST_TOL)
        out.append(
            Violation(
                "backhaul", a, cut, excess,
                f"UAVs {list(cut)} cut off from the BS from {a:.3f} s to {b:.3f} s "
                f"(at mid-interval the best tree is {excess:.3f} m beyond its ranges)",
                t_end=b,
            )
        )


def _check_separation(pieces: _Pieces, out: list[Violation]) -> float | None:
    inst = pieces.instance
    uav_pairs = ~pieces.is_bs
    if not uav_pairs.any():
        return None
    worst = math.inf
    runs: dict[tuple[int, int], list] = {}
    for n in range(len(pieces.t0)):
        A, B, C, L = pieces.quadratics(n)
        s = np.where(A > 0, np.clip(-B / np.where(A > 0, 2 * A, 1.0), 0.0, L), 0.0)
        dmin = np.sqrt(np.maximum(A * s * s + B * s + C, 0.0))
        for p in np.flatnonzero(uav_pairs):
            worst = min(worst, float(dmin[p]) - inst.d_safe)
            key = (int(pieces.pairs[p, 0]) - 1, int(pieces.pairs[p, 1]) - 1)
            short = inst.d_safe - float(dmin[p])
            if short > DIST_TOL:
                # one violation per spell below d_safe: a spell goes on into
                # this piece only if the pair was too close where it began
                run = runs.get(key)
                t_min = pieces.t0[n] + float(s[p])
                close_at_start = math.sqrt(C[p]) < inst.d_safe - DIST_TOL
                close_at_end = math.sqrt(max(A[p] * L * L + B[p] * L + C[p], 0.0)) < inst.d_safe - DIST_TOL
                if run is not None and run[4] and close_at_start and abs(run[3] - pieces.t0[n]) <= TIME_TOL:
                    if short > run[1]:
                        run[0], run[1] = t_min, short
                    run[3], run[4] = pieces.t1[n], close_at_end
                else:
                    if run is not None:
                        out.append(_separation(key, run, inst.d_safe))
                    runs[key] = [t_min, short, pieces.t0[n], pieces.t1[n], close_at_end]
    for key, run in runs.items():
        out.append(_separation(key, run, inst.d_safe))
    return worst


def _separation(key: tuple[int, int], run: list, d_safe: float) -> Violation:
    t_min, short, a, b, _ = run
    return Violation(
        "separation", t_min, key, short,
        f"UAVs {key[0]} and {key[1]} come within {d_safe - short:.3f} m (d_safe = {d_safe} m) "
        f"between {a:.3f} s and {b:.3f} s",
        t_end=b,
    )


# -- stage plan trees ---------------------------------------------------------
def _check_trees(instance: Instance, plan: StagePlan) -> list[str]:
    notes = []
    M = instance.num_uavs
    bs = np.asarray(instance.bs, dtype=float)
    S = len(plan.stages)
    for s, st in enumerate(plan.stages):
        if not st.tree:
            continue
        nxt = plan.stages[(s + 1) % S]
        edges = {tuple(sorted(e)) for e in st.tree}
        pairs = np.array(sorted(edges)).reshape(-1, 2)
        if len(edges) != M or _cut_off(M, pairs, np.ones(len(pairs), bool)):
            notes.append(f"stage {s}: the declared tree {sorted(edges)} does not span the BS and the UAVs")
            continue
        for i, j in edges:
            for where, xy in (("this stage", st.xy), ("the next stage", nxt.xy)):
                pi = bs if i == 0 else xy[i - 1]
                pj = bs if j == 0 else xy[j - 1]
                d = float(np.linalg.norm(pi - pj))
                if d > instance.range_between(i, j) + DIST_TOL:
                    notes.append(
                        f"stage {s}: tree edge ({i}, {j}) is {d:.3f} m at {where}, beyond its range "
                        f"{instance.range_between(i, j)} m"
                    )
    return notes
