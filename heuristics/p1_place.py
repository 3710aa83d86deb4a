"""Relay placement and decoding: from *who collects what, and with whom*, to a step plan.

The P1 planner searches over **stage structures**: a cyclic sequence of stages,
each a set of served ``(uav, cp)`` pairs (the CPs collected together, Lemma 1
of the paper). Every other UAV is free at that stage. :func:`decode` turns a
structure into a step plan (:mod:`heuristics.p1_steps`) whose positions are a
good start for the convex re-optimisation, and whose trees the re-optimisation
keeps:

1. **Where a free UAV would like to be** (:func:`desired`): at a stage whose
   position the search already knows (the incumbent's), there; otherwise on
   the straight way between its previous and next CP, where it would be at
   the stage's time (the idea of PMTP's extra waypoints, eqs. 34-36); a UAV
   that collects nothing stays near the BS on the side of the CPs.
2. **Relays for one stage** (:func:`place_stage`): the BS and the collecting
   UAVs are fixed; the groups of them that are not connected (in range of one
   another) are joined to the BS's group one at a time, the group that needs
   the fewest relays first (ties: the shorter gap). A gap of length ``d``
   between nodes with first range ``r_1`` needs ``n`` relays with
   ``d <= r_1 + n r_u2u``; they are put on the segment, each hop its range
   times ``d / (r_1 + n r_u2u)``, and the free UAVs whose wishes are nearest
   the slots take them. Before that, one relay is tried for all groups at
   once (a point in range of each group and of the BS's group, nearest the
   free UAV's wish): the *hub* of two collectors in the same ring. UAVs left
   over attach to the placed node that lets them stay nearest their wish.
   Then each relay is pulled towards its wish inside the disks of its tree
   neighbours (exact, :func:`heuristics.geometry.closest_point`), keeping
   ``d_safe`` from everyone. The edges used are the stage's tree.
3. **Transitions**: the flight from stage ``s`` to ``s + 1`` keeps stage
   ``s``'s tree if it is in range at both stages, else the next stage's if that
   is, else the tree of least bottleneck over both ends if its bottleneck is in
   range; otherwise the flight gets a *bridge* knot with stage ``s``'s tree
   before it and stage ``s + 1``'s after, so that each half has a tree for its
   own ends to keep (the re-optimisation places the bridge).
4. **Windows**: stages given as :class:`Kept` are copied from an earlier plan
   with their knots and durations fixed, so that the re-optimisation changes
   only the others (:class:`Decoded` says which).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from heuristics.geometry import Annulus, closest_point
from heuristics.p1_steps import StepPlan, _mst, _weights
from seamless.instance import Instance

__all__ = ["Structure", "Kept", "Decoded", "place_stage", "desired", "estimate_times", "decode", "relays_needed",
           "stage_feasible", "arrivals", "stage_rows", "solved_arrivals"]

Structure = tuple[tuple[tuple[int, int], ...], ...]  # stages of sorted (uav, cp) pairs
SEP = 1.0  # m beyond d_safe kept by placement
SLACK = 0.5  # m inside every range kept by placement
STAGGER = True  # collectors of a stage join in the order of their estimated arrival (stage_rows)


def relays_needed(instance: Instance, d: float, from_bs: bool) -> int:
    """Fewest relays that bridge a gap of ``d`` metres (from the BS or from a UAV) to a UAV."""
    r1 = instance.r_u2b if from_bs else instance.r_u2u
    if d <= r1:
        return 0
    return int(math.ceil((d - r1) / instance.r_u2u - 1e-12))


def _range(instance: Instance, i: int, j: int) -> float:
    return instance.range_between(i, j) - SLACK


class _Stage:
    """Placement state of one stage: node 0 the BS, node ``m + 1`` UAV ``m``."""

    def __init__(self, instance: Instance, pins: Mapping[int, np.ndarray]) -> None:
        self.inst = instance
        self.pos: dict[int, np.ndarray] = {0: np.asarray(instance.bs, float)}
        for m, p in pins.items():
            self.pos[m + 1] = np.asarray(p, float)
        self.edges: list[tuple[int, int]] = []
        self.relays: set[int] = set()

    def dist(self, i: int, j: int) -> float:
        return float(np.hypot(*(self.pos[i] - self.pos[j])))

    def groups(self) -> list[list[int]]:
        """Connected groups of the placed nodes (BS's group first), adding their internal edges."""
        nodes = sorted(self.pos)
        parent = {v: v for v in nodes}

        def find(v):
            while parent[v] != v:
                parent[v] = parent[parent[v]]
                v = parent[v]
            return v

        pairs = sorted(((self.dist(i, j) / _range(self.inst, i, j), i, j)
                        for i, j in itertools.combinations(nodes, 2)))
        for w, i, j in pairs:  # Kruskal: the shortest in-range edges join the groups
            if w <= 1.0 and find(i) != find(j):
                parent[find(i)] = find(j)
                self.edges.append((i, j))
        out: dict[int, list[int]] = {}
        for v in nodes:
            out.setdefault(find(v), []).append(v)
        gs = sorted(out.values(), key=lambda g: (0 not in g, g))
        return gs

    def sep_sets(self, skip: Sequence[int] = ()) -> list[Annulus]:
        d = self.inst.d_safe
        if d <= 0:
            return []
        return [Annulus(tuple(p), d + SEP, math.inf) for v, p in self.pos.items() if v != 0 and v not in skip]


def _hub(st: _Stage, groups: list[list[int]], free: list[int], want: Mapping[int, np.ndarray]):
    """One free UAV in range of every group: ``(uav, point, edges)`` nearest its wish, or ``None``."""
    inst = st.inst
    best = None
    choices = [g for g in groups]
    for combo in itertools.product(*choices):
        for m in free:
            node = m + 1
            sets = [Annulus(tuple(st.pos[v]), 0.0 if v == 0 else inst.d_safe + SEP, _range(inst, v, node))
                    for v in combo]
            sets += st.sep_sets(skip=combo)
            q = closest_point(want[m], sets)
            if q is None:
                continue
            cost = float(np.hypot(*(q - want[m])))
            if best is None or cost < best[0] - 1e-9:
                best = (cost, m, q, [(v, node) for v in combo])
    return None if best is None else best[1:]


def place_stage(instance: Instance, pins: Mapping[int, np.ndarray], want: Mapping[int, np.ndarray],
                pull: int = 2) -> tuple[np.ndarray, tuple[tuple[int, int], ...]] | None:
    """Positions of every UAV and a spanning tree in range for one stage (module docstring, step 2).

    ``pins``: the collecting UAVs' CPs; ``want``: where each free UAV would
    like to be. ``None`` if the greedy finds no placement (too few free UAVs).
    """
    inst = instance
    M = inst.num_uavs
    st = _Stage(inst, pins)
    free = [m for m in range(M) if m not in pins]
    groups = st.groups()
    if len(groups) > 1 and free:
        hub = _hub(st, groups, free, want)
        if hub is not None:
            m, q, edges = hub
            st.pos[m + 1] = q
            st.edges += edges
            st.relays.add(m + 1)
            free.remove(m)
            groups = [sorted(v for g in groups for v in g) + [m + 1]]
    while len(groups) > 1:
        home = groups[0]
        best = None
        for gi, g in enumerate(groups[1:], start=1):
            for a in g:
                for b in home:
                    d = st.dist(a, b)
                    n = relays_needed(inst, d + SLACK * 4, b == 0)
                    key = (n, d)
                    if best is None or key < best[0]:
                        best = (key, gi, a, b)
        (n, d), gi, a, b = best
        if n > len(free):
            return None
        r1 = _range(inst, 0, 1) if b == 0 else _range(inst, 1, 2)
        cap = r1 + n * _range(inst, 1, 2)
        pa, pb = st.pos[a], st.pos[b]
        slots = [pb + (pa - pb) * ((r1 + i * _range(inst, 1, 2)) / cap) for i in range(n)]
        chosen = _assign(slots, free, want)
        chain = [b] + [m + 1 for m in chosen] + [a]
        for m, p in zip(chosen, slots):
            st.pos[m + 1] = p
            st.relays.add(m + 1)
            free.remove(m)
        st.edges += list(zip(chain[:-1], chain[1:]))
        groups = [sorted(home + groups[gi] + [m + 1 for m in chosen])] + [g for i, g in enumerate(groups[1:], 1)
                                                                           if i != gi]
    for m in sorted(free, key=lambda m: m):  # the others attach where they can stay nearest their wish
        node = m + 1
        best = None
        for v in sorted(st.pos):
            sets = [Annulus(tuple(st.pos[v]), 0.0 if v == 0 else inst.d_safe + SEP, _range(inst, v, node))]
            sets += st.sep_sets(skip=(v,))
            q = closest_point(want[m], sets)
            if q is None:
                continue
            cost = float(np.hypot(*(q - want[m])))
            if best is None or cost < best[0] - 1e-9:
                best = (cost, v, q)
        if best is None:
            return None
        _, v, q = best
        st.pos[node] = q
        st.edges.append((v, node))
        st.relays.add(node)
    _pull(st, want, pull)
    xy = np.array([st.pos[m + 1] for m in range(M)])
    tree = tuple(sorted(tuple(sorted(e)) for e in st.edges))
    return xy, tree


def _assign(slots: list[np.ndarray], free: list[int], want: Mapping[int, np.ndarray]) -> list[int]:
    """The free UAVs for the relay slots, least total distance from their wishes (exact for few)."""
    n = len(slots)
    if n == 0:
        return []
    best = None
    cand = free if len(free) <= 6 else sorted(free, key=lambda m: min(np.hypot(*(want[m] - s)) for s in slots))[:6]
    for perm in itertools.permutations(cand, n):
        c = sum(float(np.hypot(*(want[m] - s))) for m, s in zip(perm, slots))
        if best is None or c < best[0] - 1e-9:
            best = (c, list(perm))
    return best[1]


def _pull(st: _Stage, want: Mapping[int, np.ndarray], rounds: int) -> None:
    """Move every relay towards its wish within its tree neighbours' ranges and ``d_safe`` (Gauss-Seidel)."""
    inst = st.inst
    adj: dict[int, list[int]] = {}
    for i, j in st.edges:
        adj.setdefault(i, []).append(j)
        adj.setdefault(j, []).append(i)
    for _ in range(rounds):
        for node in sorted(st.relays):
            m = node - 1
            sets = [Annulus(tuple(st.pos[v]), 0.0, _range(inst, v, node)) for v in adj.get(node, [])]
            sets += st.sep_sets(skip=(node,))
            q = closest_point(want[m], sets)
            if q is not None:
                st.pos[node] = q


def stage_feasible(instance: Instance, pins: Mapping[int, np.ndarray]) -> bool:
    """Quick necessary test: the collectors alone are at least ``d_safe`` apart."""
    pts = list(pins.values())
    for a, b in itertools.combinations(pts, 2):
        if float(np.hypot(*(np.asarray(a) - np.asarray(b)))) < instance.d_safe + 2 * SEP:
            return False
    return True


def estimate_times(instance: Instance, structure: Structure) -> tuple[np.ndarray, float]:
    """Rough stage start times of a structure and its cycle length (s), for :func:`desired`.

    Each stage lasts its longest hover; the flight after it takes the longest
    way any collector of the next stage has from its previous CP.
    """
    xy = instance.cp_xy
    S = len(structure)
    last: dict[int, int] = {}
    for st in structure:
        for m, k in st:
            last[m] = k
    t, starts = 0.0, []
    for s, st in enumerate(structure):
        fly = 0.0
        for m, k in st:
            if m in last:
                fly = max(fly, float(np.hypot(*(xy[k] - xy[last[m]]))) / instance.v_max)
            last[m] = k
        t += fly
        starts.append(t)
        t += max((float(instance.hover[k]) for _, k in st), default=0.0)
    del S
    return np.array(starts), t


def desired(instance: Instance, structure: Structure, known: Sequence[np.ndarray | None] | None = None,
            times: tuple[np.ndarray, float] | None = None) -> list[dict[int, np.ndarray]]:
    """Per stage, where each free UAV would like to be (module docstring, step 1).

    ``times``: every stage's start time and the cycle length (default
    :func:`estimate_times`); a free UAV's wish is its straight way from its
    previous CP (left after its hover) to its next, at the stage's time.
    """
    if times is None:
        times = estimate_times(instance, structure)
    start, T = times
    M = instance.num_uavs
    S = len(structure)
    xy = instance.cp_xy
    bs = np.asarray(instance.bs, float)
    pins = [dict(st) for st in structure]
    centre = xy.mean(axis=0) if len(xy) else bs + 1.0
    v = centre - bs
    nv = float(np.hypot(*v))
    park = bs + (v / nv if nv > 0 else np.array([1.0, 0.0])) * 0.5 * instance.r_u2b
    out: list[dict[int, np.ndarray]] = [dict() for _ in range(S)]
    for m in range(M):
        own = [s for s in range(S) if m in pins[s]]
        for s in range(S):
            if m in pins[s]:
                continue
            if known is not None and known[s] is not None:
                out[s][m] = np.asarray(known[s][m], float)
                continue
            if not own:
                out[s][m] = park + np.array([0.0, 2.0 * (instance.d_safe + SEP) * m])
                continue
            prev = max((a for a in own if a < s), default=own[-1])
            nxt = min((b for b in own if b > s), default=own[0])
            ka, kb = pins[prev][m], pins[nxt][m]
            pa, pb = xy[ka], xy[kb]
            ta = start[prev] + float(instance.hover[ka])
            span = (start[nxt] - ta) % T if T > 0 else 0.0
            lam = min(max(((start[s] - ta) % T) / span, 0.0), 1.0) if span > 0 else 0.5
            out[s][m] = pa + lam * (pb - pa)
    return out


def arrivals(instance: Instance, structure: Structure, times: tuple[np.ndarray, float] | None = None
             ) -> list[dict[int, float]]:
    """Per stage, each collector's estimated arrival at its CP, relative to the stage's start (s).

    From the stage start times (``times``, default :func:`estimate_times`):
    the collector left its previous CP after its hover there and flew
    straight at ``V_max``; one that collects nothing else arrives at 0.
    """
    if times is None:
        times = estimate_times(instance, structure)
    start, T = times
    xy = instance.cp_xy
    S = len(structure)
    own: dict[int, list[tuple[int, int]]] = {}
    for s, st in enumerate(structure):
        for m, k in st:
            own.setdefault(m, []).append((s, k))
    out: list[dict[int, float]] = [dict() for _ in range(S)]
    for m, visits in own.items():
        for i, (s, k) in enumerate(visits):
            ps, pk = visits[i - 1]
            if len(visits) == 1:
                out[s][m] = 0.0
                continue
            gap = (start[s] - start[ps]) % T if T > 0 else 0.0
            fly = float(np.hypot(*(xy[k] - xy[pk]))) / instance.v_max
            out[s][m] = float(instance.hover[pk]) + fly - gap
    return out


def solved_arrivals(instance: Instance, steps: StepPlan, durations: np.ndarray, structure: Structure
                    ) -> list[dict[int, float]]:
    """Per stage, when each collector could have been at its CP in a solved step plan, relative to
    the stage's first collection step (s; negative: it flew slower than it had to, or waited): the
    time it spent since its previous collection ended, less the time its path took at ``V_max``."""
    L = steps.num_steps
    out: list[dict[int, float]] = [dict() for _ in structure]
    own = steps.stage
    for s, st in enumerate(structure):
        idx = np.flatnonzero(own == s)
        if not len(idx):
            continue
        n0 = int(idx[0])
        for m, _ in st:
            spent = path = 0.0
            t = n0
            for _ in range(L - 1):
                prev = (t - 1) % L
                if steps.collect[prev, m] >= 0:
                    break
                spent += float(durations[prev])
                path += float(np.hypot(*(steps.q[t, m] - steps.q[prev, m])))
                t = prev
            out[s][m] = path / instance.v_max - spent
    return out


def stage_rows(instance: Instance, stage: tuple[tuple[int, int], ...], arrive: Mapping[int, float] | None
               ) -> list[np.ndarray]:
    """The collection steps of one stage: per step, the CP each UAV collects (-1: free).

    The collectors *join* one at a time in the order of their arrival
    (``arrive``, earliest first; ties and ``None``: by UAV), each starting
    to collect in the step in which it joins, and are *released* in the
    order of their hovers, shortest first, once all have joined. Durations
    are the re-optimisation's to choose and a joining step may shrink to
    nothing, so the steps contain those of a stage whose collectors all start
    together (``arrive=None``): the program is a relaxation of that one, and
    a collector that arrives early starts without waiting for the others.
    Collectors with no hover collect in no step.
    """
    M = instance.num_uavs
    hov = instance.hover
    served = [(m, k) for m, k in stage if hov[k] > 0]
    if not served:
        return []
    if arrive is None:
        joined = served
        rows = []
    else:
        joined = sorted(served, key=lambda mk: (round(float(arrive.get(mk[0], 0.0)), 6), mk[0]))
        rows = []
        for i in range(1, len(joined)):
            row = np.full(M, -1, dtype=int)
            for m, k in joined[:i]:
                row[m] = k
            rows.append(row)
    for h in sorted({float(hov[k]) for _, k in served}):
        row = np.full(M, -1, dtype=int)
        for m, k in served:
            if hov[k] >= h:
                row[m] = k
        rows.append(row)
    return rows


@dataclass(frozen=True)
class Kept:
    """A stage's steps in an earlier plan, kept verbatim by :func:`decode` (its knots fixed)."""

    q: np.ndarray
    collect: np.ndarray
    trees: tuple
    durations: np.ndarray


@dataclass(frozen=True)
class Decoded:
    """A step plan with what the re-optimisation may change: ``fixed`` knots ``(L, M)`` and
    ``fixed_durations`` ``(L,)`` (NaN where free)."""

    steps: StepPlan
    fixed: np.ndarray
    fixed_durations: np.ndarray


def decode(instance: Instance, structure: Structure, known: Sequence[tuple[np.ndarray, tuple] | None] | None = None,
           times: tuple[np.ndarray, float] | None = None, keep: Sequence[Kept | None] | None = None,
           stagger: bool | Sequence[Mapping[int, float]] | None = None) -> Decoded | None:
    """The step plan of a stage structure (module docstring), or ``None`` if a stage cannot be placed.

    ``known[s]``, where given, is ``(positions, tree)`` of stage ``s`` from an
    earlier plan: its positions are the free UAVs' wishes there, and its tree
    is kept if still in range. ``keep[s]``, where given, are stage ``s``'s
    steps of an earlier plan, copied with their knots and durations fixed (a
    step whose end knot is free keeps a free duration): the re-optimisation
    then changes only the other stages, a *window* of the plan, and its
    result is feasible for the whole plan.
    """
    M = instance.num_uavs
    S = len(structure)
    xy = instance.cp_xy
    hov = instance.hover
    keep = list(keep) if keep is not None else [None] * S
    if stagger is None:
        stagger = STAGGER
    if stagger is True:
        arrive = arrivals(instance, structure, times)
    else:
        arrive = list(stagger) if stagger else None
    want = desired(instance, structure, None if known is None else [None if k is None else k[0] for k in known],
                   times)
    pos, trees = [], []
    for s, st in enumerate(structure):
        if keep[s] is not None:
            pos.append(keep[s].q[0])
            trees.append(keep[s].trees[0])
            continue
        pins = {m: xy[k] for m, k in st}
        if not stage_feasible(instance, pins):
            return None
        got = None
        if known is not None and known[s] is not None:
            q = np.array(known[s][0], float)
            for m, p in pins.items():
                q[m] = p
            tree = known[s][1]
            w = _weights(instance, q, q)
            if tree and all(w[i, j] <= 1.0 - 1e-9 for i, j in tree) and _separated(instance, q):
                got = (q, tree)
        if got is None:
            got = place_stage(instance, pins, want[s])
        if got is None:
            return None
        pos.append(got[0])
        trees.append(got[1])
    knots, rows, step_trees, owner, fixed, fdur = [], [], [], [], [], []
    for s, st in enumerate(structure):
        kp = keep[s]
        if kp is not None:
            n = len(kp.durations)
            knots += list(kp.q)
            rows += list(kp.collect)
            step_trees += list(kp.trees)
            owner += [s] * n
            fixed += [np.ones(M, bool)] * n
            fdur += list(kp.durations[:-1])
            fdur.append(kp.durations[-1] if keep[(s + 1) % S] is not None else np.nan)
            continue
        for row in stage_rows(instance, st, arrive[s] if stagger else None):
            knots.append(pos[s])
            rows.append(row)
            step_trees.append(trees[s])
            owner.append(s)
        a, b = pos[s], pos[(s + 1) % S]
        ta, tb = trees[s], trees[(s + 1) % S]
        w = _weights(instance, a, b)
        if all(w[i, j] <= 1.0 for i, j in ta):
            fly = [ta]
        elif all(w[i, j] <= 1.0 for i, j in tb):
            fly = [tb]
        else:
            t = _mst(w)
            fly = [t] if max(w[i, j] for i, j in t) <= 1.0 else [ta, tb]
        knots.append(a)
        rows.append(np.full(M, -1, dtype=int))
        step_trees.append(fly[0])
        owner.append(s)
        if len(fly) == 2:
            knots.append(0.5 * (a + b))
            rows.append(np.full(M, -1, dtype=int))
            step_trees.append(fly[1])
            owner.append(s)
        n = len(owner) - len(fixed)
        fixed += [np.zeros(M, bool)] * n
        fdur += [np.nan] * n
    sp = StepPlan(np.stack(knots), np.stack(rows), tuple(step_trees), np.array(owner, dtype=int))
    return Decoded(sp, np.stack(fixed), np.array(fdur, float))


def _separated(instance: Instance, q: np.ndarray) -> bool:
    for a, b in itertools.combinations(range(len(q)), 2):
        if float(np.hypot(*(q[a] - q[b]))) < instance.d_safe + SEP:
            return False
    return True
