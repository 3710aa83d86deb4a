"""PMTP: the paper's point-matching trajectory planner (Algorithm 2, section III-C).

The slowest UAV ``A`` (largest ``T_m^TSP``, eq. 28) keeps its exact TSP tour:
its CPs, in tour order, are the first stages of a synchronised stage plan
(docs/model.md section 6). Working outwards from ``A`` (``A-1``, ``A+1``, ``A-2``,
``A+2``, ... as in Algorithm 2), every other UAV ``m`` is planned against its
chain neighbour ``n`` (``m + 1`` inwards, ``m - 1`` outwards), whose position
is fixed at every stage:

1. *connectable sets* (eq. 29): the stages at which ``n`` hovers within
   ``r_U2U`` of a CP of ``m``;
2. *pair matching* (eqs. 30-31): a CP of ``m`` is collected during such a
   stage, at the same time as ``n``'s work there, when its hover is no longer
   than the stage's (30) and the matched CPs, in stage order, are no farther
   apart than ``n``'s path between their stages (31); the matching is chosen
   by dynamic programming to save the most hover time;
3. *new waypoints* (P3): every unmatched CP of ``m`` gets a new stage of its
   own, inserted on the edge of ``n``'s path where ``n``'s detour to a point
   ``D_s <= ||q - p_k|| <= r_U2U`` is least, solved exactly
   (:func:`heuristics.geometry.least_detour_point`); the paper's closed form is
   evaluated beside it and the differences are reported in ``info``;
4. *path planning* (eqs. 34-36): at the stages where it collects nothing, ``m``
   waits or moves at an *extra waypoint* within ``[D_s, r_U2U]`` of ``n``, as
   close as possible to its straight way between its own CPs.

Every position of UAV ``j`` also keeps ``D_s`` from every other planned UAV at
its stage and lies within ``R_j = r_U2B + j r_U2U`` of the BS, so the chain
``BS - 0 - 1 - ... - (M-1)`` is in range at every stage; it is the tree of every
transition. Choices the paper leaves open are listed in ``heuristics/README.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heuristics.base import PlannerMethod, PlanningError, chain_tree
from heuristics.bound import lower_bound
from heuristics.repair import repair_separation
from heuristics.geometry import Annulus, closest_point, feasible, least_detour_point, paper_p3_point
from seamless.instance import Instance
from seamless.method import Options, Progress, option, register
from seamless.plan import Stage, StagePlan

__all__ = ["PmtpOptions", "Pmtp", "plan_pmtp"]

EPS = 1e-9
EDGE_CANDIDATES = 8  # (P3) is solved on the edges of n's path nearest the CP, for speed


@dataclass
class _Stage:
    pos: dict[int, np.ndarray] = field(default_factory=dict)
    serve: list[tuple[int, int]] = field(default_factory=list)

    def tau(self, inst: Instance) -> float:
        return max((inst.cps[k].hover for _, k in self.serve), default=0.0)


class _Planner:
    def __init__(self, inst: Instance, tours: list[list[int]], A: int) -> None:
        self.inst = inst
        self.tours = tours
        self.A = A
        self.bs = np.asarray(inst.bs, dtype=float)
        self.xy = inst.cp_xy
        self.reach = [inst.r_u2b + j * inst.r_u2u for j in range(inst.num_uavs)]
        self.planned: list[int] = []
        self.stages: list[_Stage] = []
        self._edge_cache: dict[tuple[int, int, int], Any] = {}
        self.info: dict[str, Any] = {
            "slowest_uav": A,
            "matched": {},
            "joined": {},
            "inserted": {},
            "p3_solves": 0,
            "p3_paper_differs": 0,
            "p3_paper_infeasible": 0,
            "p3_paper_extra_detour_max": 0.0,
        }

    # -- constraint sets -----------------------------------------------------
    def sets_for(self, m: int, st: _Stage, n: int | None, extra: list[np.ndarray] = ()) -> list[Annulus]:
        """Where UAV ``m`` may be at stage ``st``: in range of ``n``, D_s from the others, within reach."""
        inst = self.inst
        out = [Annulus(tuple(self.bs), 0.0, self.reach[m])]
        for j, q in st.pos.items():
            if j == m:
                continue
            hi = inst.r_u2u if j == n else math.inf
            out.append(Annulus(tuple(q), inst.d_safe, hi))
        for q in extra:
            out.append(Annulus(tuple(q), inst.d_safe, math.inf))
        return out

    # -- Algorithm 2 --------------------------------------------------------------
    def run(self) -> list[_Stage]:
        inst, A = self.inst, self.A
        self.stages = [_Stage({A: self.xy[k].copy()}, [(A, k)]) for k in self.tours[A]]
        if not self.stages:  # no CP at all: one stage, nothing served
            self.stages = [_Stage({A: self._park(A)})]
        self.planned = [A]
        order = []
        for d in range(1, inst.num_uavs):
            if A - d >= 0:
                order.append(A - d)
            if A + d < inst.num_uavs:
                order.append(A + d)
        for m in order:
            self.plan_uav(m, m + 1 if m < A else m - 1)
        return self.stages

    def _park(self, m: int) -> np.ndarray:
        """A stand-by position of UAV ``m`` when nothing else fixes one."""
        r = min(self.reach[m], self.inst.r_u2b) * 0.5
        return self.bs + r * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])

    def plan_uav(self, m: int, n: int) -> None:
        inst = self.inst
        matched = self.match(m, n)
        for s, k in matched:
            self.stages[s].pos[m] = self.xy[k].copy()
            self.stages[s].serve.append((m, k))
        # anchors are remembered by identity: stage indices shift as stages are inserted
        anchors = {id(self.stages[s]) for s, _ in matched}
        rest = [k for k in self.tours[m] if k not in {k for _, k in matched}]
        counts = {"matched": len(matched), "joined": 0, "inserted": 0}
        while rest:
            cum, total = self._path(n)
            pts = [(cum[s], st.pos[m]) for s, st in enumerate(self.stages) if id(st) in anchors]
            best = None
            for k in rest:
                for cand in self.options(m, n, k, cum, total, pts):
                    if best is None or cand[0] < best[0]:
                        best = cand + (k,)
            if best is None:
                raise PlanningError(f"PMTP: no stage can take CP {rest[0]} of UAV {m} next to UAV {n}")
            _, kind, s, new, k = best
            if kind == "join":
                st = self.stages[s]
                st.pos[m] = self.xy[k].copy()
                st.serve.append((m, k))
                anchors.add(id(st))
                counts["joined"] += 1
            else:
                self.stages.insert(s + 1, new)
                anchors.add(id(new))
                counts["inserted"] += 1
            rest.remove(k)
        for key, v in counts.items():
            self.info[key][m] = v
        self.extra_waypoints(m, n, anchors)
        self.planned.append(m)

    def _path(self, n: int) -> tuple[np.ndarray, float]:
        """``n``'s way from stage 0 to every stage, and round the whole cycle (m)."""
        pos = np.array([st.pos[n] for st in self.stages])
        step = np.linalg.norm(np.roll(pos, -1, axis=0) - pos, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(step)])
        return cum[:-1], float(cum[-1])

    @staticmethod
    def _lag(pts: list[tuple[float, np.ndarray]], t: float, p: np.ndarray, total: float, grow: float = 0.0) -> float:
        """How much farther than ``n`` UAV ``m`` must fly if it is at ``p`` at ``n``'s way mark ``t``.

        ``pts`` are ``m``'s fixed points with their way marks; between two of
        them ``m`` keeps pace with ``n`` as long as its straight leg is no longer
        than ``n``'s way, the idea of eq. (31). ``grow`` lengthens ``n``'s way
        after ``t`` (a detour inserted there).
        """
        if not pts:
            return 0.0
        marks = [tp for tp, _ in pts]
        i = int(np.searchsorted(marks, t, side="right"))
        (tp, pp), (tx, px) = pts[i - 1], pts[i % len(pts)]  # i - 1 = -1 wraps round
        before = (t - tp) % total if total > 0 else 0.0
        span = (tx - tp) % total if total > 0 else 0.0
        if span <= 0:
            span = total
        after = span - before
        lag = lambda d, way: max(0.0, d - way)  # noqa: E731
        return (lag(float(np.hypot(*(p - pp))), before) + lag(float(np.hypot(*(px - p))), after + grow)
                - lag(float(np.hypot(*(px - pp))), span))

    def options(self, m, n, k, cum, total, pts):
        """Ways to serve an unmatched CP ``k`` of ``m``, each ``(cost in s, kind, stage, new stage)``.

        ``join``: collect during an existing stage where ``n`` is in range, the
        stage growing if ``k`` needs longer (the paper's (30) given up, not its
        range); ``insert``: a new stage with ``n`` at the (P3) waypoint.
        """
        inst = self.inst
        p_k = self.xy[k]
        hover = inst.cps[k].hover
        S = len(self.stages)
        for s, st in enumerate(self.stages):
            if m not in st.pos and feasible(p_k, self.sets_for(m, st, n)):
                cost = max(0.0, hover - st.tau(inst)) + self._lag(pts, cum[s], p_k, total) / inst.v_max
                yield cost, "join", s, None
        for s in self._nearest_edges(n, p_k):
            a, b = self.stages[s], self.stages[(s + 1) % S]
            key = (k, id(a), id(b))
            if key not in self._edge_cache:
                self._edge_cache[key] = self._edge(m, n, k, a, b)
            ev = self._edge_cache[key]
            if ev is None:
                continue
            new, extra, to_q, detour = ev
            lag = self._lag(pts, cum[s] + to_q, p_k, total, grow=detour)
            yield hover + max(extra, lag) / inst.v_max, "insert", s, new

    # -- step 1-2: connectable sets and matching (eqs. 29-31) ------------------
    def match(self, m: int, n: int) -> list[tuple[int, int]]:
        inst = self.inst
        S = len(self.stages)
        pos_n = np.array([st.pos[n] for st in self.stages])
        step = np.linalg.norm(np.roll(pos_n, -1, axis=0) - pos_n, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(step)])  # n's path length from stage 0
        total = float(cum[-1])
        cands = []  # (stage, cp)
        for s, st in enumerate(self.stages):
            tau = st.tau(inst)
            if tau <= 0:
                continue
            sets = self.sets_for(m, st, n)
            for k in self.tours[m]:
                if inst.cps[k].hover <= tau + EPS and feasible(self.xy[k], sets):
                    cands.append((s, k))
        if not cands:
            return []
        hov = np.array([inst.cps[k].hover for _, k in cands])
        best = hov.copy()
        parent = np.full(len(cands), -1)
        xy = self.xy
        for i, (si, ki) in enumerate(cands):
            for j in range(i):
                sj, kj = cands[j]
                if sj >= si or kj == ki:
                    continue
                if np.hypot(*(xy[ki] - xy[kj])) <= cum[si] - cum[sj] + EPS and best[j] + hov[i] > best[i]:
                    best[i] = best[j] + hov[i]
                    parent[i] = j
        i = int(np.argmax(best))
        chain = []
        while i >= 0:
            chain.append(cands[i])
            i = int(parent[i])
        chain.reverse()
        seen, out = set(), []
        for s, k in chain:  # a CP matched twice keeps its first stage; (31) survives by the triangle inequality
            if k not in seen:
                seen.add(k)
                out.append((s, k))
        # the closing leg, from the last matched stage round to the first, obeys (31) too
        while len(out) > 1:
            (s0, k0), (s1, k1) = out[0], out[-1]
            if np.hypot(*(xy[k0] - xy[k1])) <= total - (cum[s1] - cum[s0]) + EPS:
                break
            out.pop()
        del S
        return out

    # -- step 3: new waypoints (P3) and insertion ---------------------------------
    def _nearest_edges(self, n: int, p: np.ndarray) -> np.ndarray:
        """The ``EDGE_CANDIDATES`` edges of ``n``'s path nearest ``p`` (where (P3) is tried)."""
        a = np.array([st.pos[n] for st in self.stages])
        b = np.roll(a, -1, axis=0)
        d = b - a
        L2 = np.einsum("ij,ij->i", d, d)
        t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
        dist = np.hypot(*(a + t[:, None] * d - p).T)
        return np.argsort(dist, kind="stable")[:EDGE_CANDIDATES]

    def _edge(self, m: int, n: int, k: int, a: _Stage, b: _Stage):
        """A new stage for CP ``k`` between ``a`` and ``b`` (P3).

        Returns the stage, the flight it adds for the planned UAVs, ``n``'s way
        from ``a`` to its new waypoint, and ``n``'s detour; ``None`` if no
        waypoint is possible there.
        """
        inst = self.inst
        p_k = self.xy[k]
        sets = [Annulus(tuple(p_k), inst.d_safe, inst.r_u2u), Annulus(tuple(self.bs), 0.0, self.reach[n])]
        sol = least_detour_point(a.pos[n], b.pos[n], sets)
        if sol is None:
            return None
        q, detour = sol
        self._compare_with_paper(p_k, a.pos[n], b.pos[n], sets, detour)
        new = _Stage({m: p_k.copy(), n: q}, [(m, k)])
        if not self._follow(new, a, b, n, m):
            return None

        def moved(x: _Stage, y: _Stage) -> float:
            return max(float(np.hypot(*(x.pos[j] - y.pos[j]))) for j in self.planned)

        to_q = float(np.hypot(*(q - a.pos[n])))
        return new, moved(a, new) + moved(new, b) - moved(a, b), to_q, detour

    def _follow(self, new: _Stage, a: _Stage, b: _Stage, n: int, m: int) -> bool:
        """Place the other planned UAVs at a new stage between ``a`` and ``b``.

        Each follows its chain neighbour on ``n``'s side: it goes to the point
        nearest its straight way from ``a`` to ``b`` (taken at the fraction of
        ``n``'s way) that is within ``[D_s, r_U2U]`` of that neighbour, within
        its reach, and ``D_s`` from everyone placed so far.
        """
        inst = self.inst
        da = np.hypot(*(new.pos[n] - a.pos[n]))
        db = np.hypot(*(b.pos[n] - new.pos[n]))
        lam = da / (da + db) if da + db > 0 else 0.5
        others = [j for j in self.planned if j != n]
        for j in sorted((j for j in others if j > n)) + sorted((j for j in others if j < n), reverse=True):
            nb = j - 1 if j > n else j + 1
            target = a.pos[j] + lam * (b.pos[j] - a.pos[j])
            sets = [Annulus(tuple(self.bs), 0.0, self.reach[j]), Annulus(tuple(new.pos[nb]), inst.d_safe, inst.r_u2u)]
            sets += [Annulus(tuple(q), inst.d_safe, math.inf) for i, q in new.pos.items() if i != nb]
            q = closest_point(target, sets)
            if q is None:
                return False
            new.pos[j] = q
        del m
        return True

    def _compare_with_paper(self, p_k, a, b, sets, detour: float) -> None:
        info = self.info
        info["p3_solves"] += 1
        q = paper_p3_point(p_k, a, b, self.inst.r_u2u)
        paper = float(np.hypot(*(a - q)) + np.hypot(*(q - b)) - np.hypot(*(a - b)))
        if not feasible(q, sets):
            info["p3_paper_infeasible"] += 1
        if paper > detour + 1e-6:
            info["p3_paper_differs"] += 1
            info["p3_paper_extra_detour_max"] = max(info["p3_paper_extra_detour_max"], paper - detour)

    # -- step 4: extra waypoints (eqs. 34-36) -------------------------------------
    def extra_waypoints(self, m: int, n: int, anchors: set[int]) -> None:
        S = len(self.stages)
        idx = [s for s, st in enumerate(self.stages) if id(st) in anchors]
        if not idx:  # nothing to collect: a relay that moves as little as it can
            prev = None
            for s, st in enumerate(self.stages):
                target = self._park(m) if prev is None else prev
                q = closest_point(target, self.sets_for(m, st, n))
                if q is None:
                    raise PlanningError(f"PMTP: no relay position for UAV {m} at stage {s}")
                st.pos[m] = prev = q
            return
        for i, a in enumerate(idx):
            b = idx[(i + 1) % len(idx)]
            run = [(a + d) % S for d in range(1, (b - a) % S or S)]
            if not run:
                continue
            pa, pb = self.stages[a].pos[m], self.stages[b].pos[m]
            # n's path along the run, to pace m's straight way from pa to pb
            walk = [a] + run + [b]
            steps = [np.hypot(*(self.stages[walk[t + 1]].pos[n] - self.stages[walk[t]].pos[n])) for t in range(len(walk) - 1)]
            total = sum(steps)
            done = 0.0
            for t, s in enumerate(run):
                done += steps[t]
                lam = done / total if total > 0 else (t + 1) / (len(run) + 1)
                q = closest_point(pa + lam * (pb - pa), self.sets_for(m, self.stages[s], n))
                if q is None:
                    raise PlanningError(f"PMTP: no extra waypoint for UAV {m} at stage {s}")
                self.stages[s].pos[m] = q


@dataclass(frozen=True)
class PmtpOptions(Options):
    """Options of PMTP."""

    tsp_time_limit: float | None = option(
        None, "time limit of every exact TSP solve (s); none: until proven optimal", above=0)


def plan_pmtp(instance: Instance, options: PmtpOptions | None = None, /,
              **overrides: Any) -> tuple[StagePlan, dict[str, Any]]:
    """Plan with PMTP (Algorithm 2); returns the stage plan and what it did.

    The assignment is by region (eq. 18); ``options`` (or ``overrides``) are
    :class:`PmtpOptions`.
    """
    tsp_time_limit = PmtpOptions.build(options, **overrides).tsp_time_limit
    lb = lower_bound(instance, time_limit=tsp_time_limit)
    tours = [list(u.tour) for u in lb.per_uav]
    planner = _Planner(instance, tours, lb.slowest)
    stages = planner.run()
    M = instance.num_uavs
    tree = chain_tree(M)
    out = StagePlan(
        stages=tuple(
            Stage(np.array([st.pos[m] for m in range(M)]), tuple(st.serve), tree) for st in stages
        ),
        method="pmtp",
        assignment="region",
    )
    out, repairs = repair_separation(instance, out)
    info = dict(planner.info)
    info["separation_repairs"] = repairs
    info["t_low"] = lb.t_low
    info["num_stages"] = len(out.stages)
    for key in ("matched", "joined", "inserted"):
        info[key] = {str(k): v for k, v in info[key].items()}
    return out, info


@register
class Pmtp(PlannerMethod):
    """PMTP as a method: its stage plan, verified."""

    name = "pmtp"
    summary = "PMTP, the paper's point-matching planner (Algorithm 2)"
    options_type = PmtpOptions
    makes_stage_plan = True

    def plan(self, instance: Instance, options: PmtpOptions, progress: Progress):
        return plan_pmtp(instance, options)
