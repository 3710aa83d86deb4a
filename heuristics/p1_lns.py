"""Large neighbourhood search over stage structures, every candidate re-optimised asynchronously.

A *structure* (:mod:`heuristics.p1_place`) says which CPs are collected
together and in which order, and by whom. Its value is the completion time of
its step plan after the exact convex re-optimisation of
:mod:`heuristics.p1_steps`: the UAVs wait only where a range or a hover
requires it. The search (an adaptive LNS in the manner of Ropke and Pisinger)
repeats:

1. **destroy**: remove a few CPs from the current structure, chosen at random,
   by relatedness (a CP and its nearest neighbours), by stage (all CPs of a
   stage), by route (consecutive CPs of one UAV) or from the busiest UAV (the
   one whose collections and flights between them take longest); or change
   the order only (move a stage elsewhere, or reverse a run of stages); or
   exchange two UAVs' roles on a run of stages (*swap*); or decode the same
   structure afresh so that placement picks new trees (*retree*);
2. **repair**: put each removed CP back where it costs least by a fast
   estimate (below), as a new stage or *joined* to an existing stage whose
   collectors it then collects with, served by any UAV (``"joint"``) or by its
   region owner (``"region"``);
3. **evaluate**: decode and re-optimise (one Ipopt solve, over the stages the
   move touched and their neighbours only: the others keep their steps); a
   candidate within ``RETREE_WITHIN`` of the best also gets better trees;
4. **accept** by record-to-record travel: a candidate within a threshold of
   the best completion time replaces the current one; the threshold falls
   from ``ACCEPT`` to 0 over each cycle of ``CYCLE`` iterations, and every
   cycle starts again from the best.

In joint mode the search first moves by region only (as in region mode), until
``PHASE_STALL`` iterations bring no new best or ``PHASE_MAX`` have run: so
joint mode explores everything region mode does before it looks further.

Operators are drawn by adaptive weights (scores for a new best, an
improvement, an acceptance). Every random draw comes from one seeded
generator and nothing reads the clock except to stop, so with a fixed seed
and iteration budget the search is the same on every run.

**Insertion estimate.** From the current plan's timing: for CP ``k`` (hover
``h``) served by UAV ``m`` at a place in the sequence, let ``W`` be the time
between ``m``'s previous collection's end and its next collection's start,
and ``travel`` its flight from the previous CP to ``k`` and on to the next.
A new stage costs ``h + max(0, travel - W)``; a join costs ``max(0, travel +
h - W) + max(0, h - stage length)``. Both add ``gap / V_max``, ``gap`` the
distance by which ``p_k`` is out of range of every other node at that
moment (someone must fly that far to link it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from heuristics.p1_place import Kept, Structure, decode, place_stage, stage_feasible
from heuristics.p1_steps import StepPlan, bottleneck_trees, reoptimise, separation_rows, to_plan
from seamless.instance import Instance
from seamless.plan import Plan
from seamless.verify import verify

__all__ = ["Candidate", "Evaluator", "Search", "structure_of", "OPERATORS"]

ACCEPT = 0.04  # record-to-record: accept within this fraction of the best at the start of a cycle ...
CYCLE = 200  # ... falling linearly to 0 over a cycle of this many iterations, each cycle starting from the best
PHASE_STALL, PHASE_MAX = 20, 60  # joint mode searches by region first: until this many iterations
# bring no new best, or this many in all
OPERATORS = ("random", "related", "stage", "route", "busiest", "move_stage", "reverse", "swap", "retree")
NOISE = 0.05  # relative noise on every insertion estimate
SCORE_BEST, SCORE_BETTER, SCORE_ACCEPTED = 10.0, 4.0, 1.0
REACTION = 0.2  # weight update per segment
SEGMENT = 25  # iterations per weight update
TREE_ROUNDS = 3  # least-bottleneck tree rounds per promising candidate
RETREE_WITHIN = 0.15  # candidates within 15 % of the best get their trees improved
WINDOW_PAD = 1  # stages on each side of a touched stage that are re-optimised with it


def structure_of(stage_serves) -> Structure:
    """A structure from a sequence of served pair lists (stages serving nothing are dropped)."""
    return tuple(tuple(sorted((int(m), int(k)) for m, k in serve)) for serve in stage_serves if serve)


@dataclass(frozen=True)
class Candidate:
    """A structure, its re-optimised step plan and completion time."""

    structure: Structure
    steps: StepPlan
    durations: np.ndarray
    T: float

    def kept(self, s: int) -> Kept:
        """Stage ``s``'s steps, knots and durations, to be kept verbatim in a window solve."""
        idx = np.flatnonzero(self.steps.stage == s)
        return Kept(self.steps.q[idx].copy(), self.steps.collect[idx].copy(),
                    tuple(self.steps.trees[n] for n in idx), self.durations[idx].copy())

    def known(self) -> dict[tuple, tuple[np.ndarray, tuple]]:
        """Every stage's positions at its start and tree, keyed by its served pairs."""
        out = {}
        own = self.steps.stage
        for s, st in enumerate(self.structure):
            idx = np.flatnonzero(own == s)
            if len(idx):
                out[st] = (self.steps.q[idx[0]].copy(), self.steps.trees[idx[0]])
        return out


@dataclass
class Counters:
    evaluations: int = 0
    decode_failed: int = 0
    solve_failed: int = 0
    polished: int = 0
    verify_failed: int = 0
    separation_rounds: int = 0
    retree_solves: int = 0
    window_solves: int = 0


class Evaluator:
    """Decodes, re-optimises, polishes and verifies structures for one instance."""

    def __init__(self, instance: Instance, assignment: str) -> None:
        self.inst = instance
        self.assignment = assignment
        self.count = Counters()

    def evaluate(self, structure: Structure, known: dict | None = None,
                 times: tuple[np.ndarray, float] | None = None, retree_below: float = math.inf,
                 keep: list[Kept | None] | None = None) -> Candidate | None:
        """Decode and solve (only the stages not in ``keep``); if the result is below
        ``retree_below``, improve its trees too (:meth:`retree`)."""
        self.count.evaluations += 1
        kn = None if known is None else [known.get(st) for st in structure]
        dec = decode(self.inst, structure, kn, times, keep)
        if dec is None:
            self.count.decode_failed += 1
            return None
        window = None if keep is None or all(k is None for k in keep) else (dec.fixed, dec.fixed_durations)
        if window is not None:
            self.count.window_solves += 1
        cand = self.solve(structure, dec.steps, window=window)
        if cand is not None and cand.T < retree_below:
            cand = self.retree(cand, window=window)
        return cand

    def retree(self, cand: Candidate, rounds: int = TREE_ROUNDS, window=None) -> Candidate:
        """Re-solve with the least-bottleneck trees of the optimum while that helps (monotone: the
        optimum keeps its new trees in range, so it stays feasible). In a window solve only the
        steps that may move change their trees."""
        for _ in range(rounds):
            trees = bottleneck_trees(self.inst, cand.steps)
            if window is not None:
                fixed, fdur = window
                L = cand.steps.num_steps
                trees = tuple(old if (fixed[n].all() and fixed[(n + 1) % L].all() and not np.isnan(fdur[n]))
                              else new for n, (old, new) in enumerate(zip(cand.steps.trees, trees)))
            if trees == cand.steps.trees:
                break
            self.count.retree_solves += 1
            new = self.solve(cand.structure, replace(cand.steps, trees=trees), window=window)
            if new is None or new.T >= cand.T - 1e-6:
                break
            cand = new
        return cand

    def solve(self, structure: Structure, sp: StepPlan, sep=None, window=None) -> Candidate | None:
        fixed, fdur = (None, None) if window is None else window
        res = reoptimise(self.inst, sp, sep=sep, fixed=fixed, fixed_durations=fdur)
        if res.steps is None:
            self.count.solve_failed += 1
            return None
        return Candidate(structure, res.steps, res.durations, float(res.durations.sum()))

    def polish(self, cand: Candidate, rounds: int = 2 * TREE_ROUNDS) -> tuple[Candidate, Plan] | None:
        """Better trees (least bottleneck at the optimum, re-solved while it helps), then the verifier.

        A plan the verifier rejects for ``d_safe`` gets separation rows for the
        offending pairs and steps and is solved again (up to 3 times).
        """
        self.count.polished += 1
        full = self.solve(cand.structure, cand.steps)  # the whole plan free: never worse than a window's
        best = self.retree(full if full is not None and full.T < cand.T else cand, rounds)
        extra: set[tuple[int, int, int]] = set()
        for _ in range(4):
            plan = to_plan(self.inst, best.steps, best.durations, assignment=self.assignment)
            rep = verify(self.inst, plan)
            if rep.feasible:
                return best, plan
            bad = [v for v in rep.violations if v.kind == "separation"]
            if len(bad) != len(rep.violations):
                self.count.verify_failed += 1
                return None
            self.count.separation_rounds += 1
            tk = np.concatenate([[0.0], np.cumsum(best.durations)])
            L = best.steps.num_steps
            for v in bad:
                n = int(np.clip(np.searchsorted(tk, v.t, side="right") - 1, 0, L - 1))
                for dn in (-1, 0, 1):
                    extra.add((min(v.uavs), max(v.uavs), (n + dn) % L))
            new = self.solve(best.structure, best.steps, sep=separation_rows(self.inst, best.steps, extra=extra))
            if new is None:
                self.count.verify_failed += 1
                return None
            best = new
        self.count.verify_failed += 1
        return None


# -- timing of the current plan, for the insertion estimate ------------------------------
@dataclass
class _Slot:
    """One stage of the structure under change, with what the current plan knows of it.

    ``start``/``end``: its collection's start and end in the current plan;
    ``pos``: every UAV's position at its start; ``tree``: its tree there;
    ``dirty``: its pins changed, so ``pos`` and ``tree`` are only hints.
    """

    pins: dict[int, int]
    start: float
    end: float
    pos: np.ndarray
    tree: tuple
    dirty: bool = False
    old: int | None = None  # its index in the current structure, if it is one of its stages

    def key(self) -> tuple:
        return tuple(sorted(self.pins.items()))


def _slots(cand: Candidate) -> list[_Slot]:
    tk = np.concatenate([[0.0], np.cumsum(cand.durations)])
    out = []
    own = cand.steps.stage
    for s, st in enumerate(cand.structure):
        idx = np.flatnonzero(own == s)
        hover = [n for n in idx if (cand.steps.collect[n] >= 0).any()]
        first = int(idx[0])
        end = tk[hover[-1] + 1] if hover else tk[first]
        out.append(_Slot(dict(st), float(tk[first]), float(end), cand.steps.q[first].copy(),
                         cand.steps.trees[first], old=s))
    return out


def _relabel(tree: tuple, a: int, b: int) -> tuple:
    """A tree with UAVs ``a`` and ``b`` exchanged (nodes ``a + 1``, ``b + 1``)."""
    f = {a + 1: b + 1, b + 1: a + 1}
    return tuple(sorted(tuple(sorted((f.get(i, i), f.get(j, j)))) for i, j in tree))


class Search:
    """The adaptive LNS (module docstring). ``step()`` runs one iteration."""

    def __init__(self, instance: Instance, assignment: str, evaluator: Evaluator, start: Candidate,
                 seed: int, on_best: Callable[[Candidate], Candidate | None]) -> None:
        self.inst = instance
        self.assignment = assignment
        self.mode = "region" if assignment == "joint" and instance.num_uavs > 1 else assignment
        self.ev = evaluator
        self.rng = np.random.default_rng(seed)
        self.cur = start
        self.best = start
        self.on_best = on_best  # polishes and verifies a candidate; the verified one, or None
        self.weights = np.ones(len(OPERATORS))
        if instance.num_uavs < 2:
            self.weights[OPERATORS.index("swap")] = 0.0
        self.scores = np.zeros(len(OPERATORS))
        self.uses = np.zeros(len(OPERATORS))
        self.it = 0
        self.since_best = 0
        self.stats: dict[str, Any] = {"accepted": 0, "improved_current": 0, "new_best": 0, "restarts": 0,
                                      "by_operator": {d: [0, 0] for d in OPERATORS}}
        K = instance.num_cps
        xy = instance.cp_xy
        self.near = np.argsort(np.linalg.norm(xy[:, None] - xy[None], axis=2), axis=1) if K else np.zeros((0, 0))
        self.qmax = max(1, min(4, math.ceil(K / 5)))

    # -- operators ------------------------------------------------------------------
    def _destroy(self, op: str, slots: list[_Slot]) -> list[int]:
        """Remove CPs from ``slots`` (in place, marking them dirty) by operator ``op``; returns them."""
        rng = self.rng
        K = self.inst.num_cps
        q = int(rng.integers(1, self.qmax + 1))
        where = {k: s for s, sl in enumerate(slots) for k in sl.pins.values()}
        if op == "related":
            k0 = int(rng.integers(K))
            ks = [int(k) for k in self.near[k0][:q]]
        elif op == "stage":
            s = int(rng.integers(len(slots)))
            ks = list(slots[s].pins.values())
            if len(ks) < q and len(slots) > 1:
                ks += list(slots[(s + 1) % len(slots)].pins.values())
            ks = ks[: max(q, 1)]
        elif op in ("route", "busiest"):
            if op == "route":
                m = int(rng.integers(self.inst.num_uavs))
            else:
                m = int(np.argmax(self._busy(slots)))
            mine = [sl.pins[m] for sl in slots if m in sl.pins]
            if not mine:
                ks = [int(k) for k in rng.choice(K, size=min(q, K), replace=False)]
            elif op == "route":
                i = int(rng.integers(len(mine)))
                ks = [mine[(i + j) % len(mine)] for j in range(min(q, len(mine)))]
            else:
                ks = [int(k) for k in rng.choice(mine, size=min(q, len(mine)), replace=False)]
        else:  # random
            ks = [int(k) for k in rng.choice(K, size=min(q, K), replace=False)]
        ks = list(dict.fromkeys(ks))
        for k in ks:
            sl = slots[where[k]]
            for m in [m for m, kk in sl.pins.items() if kk == k]:
                del sl.pins[m]
            sl.dirty = True
        return ks

    def _busy(self, slots: list[_Slot]) -> np.ndarray:
        """Per UAV, its hover plus the length of its closed route through its CPs, over ``V_max`` (s)."""
        inst = self.inst
        xy = inst.cp_xy
        out = np.zeros(inst.num_uavs)
        for m in range(inst.num_uavs):
            ks = [sl.pins[m] for sl in slots if m in sl.pins]
            if ks:
                pts = xy[ks]
                out[m] = inst.hover[ks].sum() + np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1).sum() / inst.v_max
        return out

    def _servers(self, k: int) -> list[int]:
        return [self.inst.cps[k].uav] if self.mode == "region" else list(range(self.inst.num_uavs))

    def _repair(self, slots: list[_Slot], ks: list[int], T: float) -> None:
        """Greedy cheapest insertion of ``ks`` into ``slots`` (in place) by the estimate of the docstring."""
        inst = self.inst
        xy = inst.cp_xy
        hov = inst.hover
        v = inst.v_max
        bs = np.asarray(inst.bs, float)
        order = list(ks)
        self.rng.shuffle(order)
        for k in order:
            p = xy[k]
            h = float(hov[k])
            options = []
            S = len(slots)
            for m in self._servers(k):
                own = [i for i, sl in enumerate(slots) if m in sl.pins]
                for i in range(S + 1):  # i < S: join slot i (if m is free there); any i: a new stage before slot i
                    for join in (True, False):
                        if join and (i == S or m in slots[i].pins):
                            continue
                        ref = slots[i % S] if S else None
                        prev = max((j for j in own if j < i), default=own[-1] if own else None)
                        nxt = min((j for j in own if j >= i + (1 if join else 0)), default=own[0] if own else None)
                        if prev is None:
                            pa = pb = (ref.pos[m] if ref is not None else bs)
                            W = T
                        else:
                            pa, pb = xy[slots[prev].pins[m]], xy[slots[nxt].pins[m]]
                            W = (slots[nxt].start - slots[prev].end) % T if T > 0 else 0.0
                            if prev == nxt and W == 0.0:
                                W = T
                        travel = (float(np.hypot(*(p - pa))) + float(np.hypot(*(pb - p)))) / v
                        if join:
                            sl = slots[i]
                            if any(float(np.hypot(*(xy[kk] - p))) < inst.d_safe + 2.0 for kk in sl.pins.values()):
                                continue
                            cost = max(0.0, travel + h - W) + max(0.0, h - (sl.end - sl.start))
                            others = [sl.pos[j] for j in range(inst.num_uavs) if j != m]
                        else:
                            cost = h + max(0.0, travel - W)
                            src = slots[i - 1] if S else None
                            others = [] if src is None else [src.pos[j] for j in range(inst.num_uavs) if j != m]
                        gap = float(np.hypot(*(p - bs))) - inst.r_u2b
                        for q_ in others:
                            gap = min(gap, float(np.hypot(*(p - q_))) - inst.r_u2u)
                        cost += max(0.0, gap) / v
                        cost *= 1.0 + NOISE * float(self.rng.random())
                        options.append((cost, len(options), m, i, join))
            options.sort()
            for _, _, m, i, join in options:
                if not join or self._placeable(slots[i], m, k):
                    break
            if join:
                slots[i].pins[m] = k
                slots[i].dirty = True
            else:
                ref = slots[i - 1] if slots else None
                t = ref.end if ref is not None else 0.0
                pos = ref.pos.copy() if ref is not None else np.tile(bs, (inst.num_uavs, 1))
                slots.insert(i, _Slot({m: k}, t, t + h, pos, (), dirty=True))

    def _placeable(self, sl: _Slot, m: int, k: int) -> bool:
        """Whether relays can be placed for ``sl``'s collectors with UAV ``m`` added at CP ``k``."""
        xy = self.inst.cp_xy
        pins = {j: xy[kk] for j, kk in sl.pins.items()}
        pins[m] = xy[k]
        want = {j: sl.pos[j] for j in range(self.inst.num_uavs) if j not in pins}
        return stage_feasible(self.inst, pins) and place_stage(self.inst, pins, want, pull=0) is not None

    def _swap(self, slots: list[_Slot]) -> None:
        """Exchange two UAVs' roles on a run of stages: where both are free (``"region"``), or
        everywhere on the run, collections included (``"joint"``)."""
        rng = self.rng
        S = len(slots)
        a, b = (int(x) for x in rng.choice(self.inst.num_uavs, size=2, replace=False))
        i = int(rng.integers(S))
        n = int(rng.integers(1, S + 1))
        for j in range(n):
            sl = slots[(i + j) % S]
            if self.mode == "region" and (a in sl.pins or b in sl.pins):
                continue
            pins = {}
            for m, k in sl.pins.items():
                pins[b if m == a else a if m == b else m] = k
            sl.pins = pins
            sl.pos = sl.pos.copy()
            sl.pos[[a, b]] = sl.pos[[b, a]]
            sl.tree = _relabel(sl.tree, a, b)
            sl.dirty, sl.old = False, None  # its content changed, its known positions and tree did with it

    # -- one iteration --------------------------------------------------------------------
    def step(self) -> None:
        self.it += 1
        rng = self.rng
        oi = int(rng.choice(len(OPERATORS), p=self.weights / self.weights.sum()))
        op = OPERATORS[oi]
        self.uses[oi] += 1
        cur = self.cur
        slots = _slots(cur)
        S = len(slots)
        times = None
        if op == "move_stage" and S > 2:
            i, j = (int(x) for x in rng.choice(S, size=2, replace=False))
            slots.insert(j, slots.pop(i))
        elif op == "reverse" and S > 3:
            i, j = sorted(int(x) for x in rng.choice(S, size=2, replace=False))
            slots[i:j + 1] = slots[i:j + 1][::-1]
        elif op == "swap" and S > 0:
            self._swap(slots)
            times = (np.array([sl.start for sl in slots]), cur.T)
        elif op == "retree":
            for sl in slots:
                sl.dirty = True
            times = (np.array([sl.start for sl in slots]), cur.T)
        elif S > 0:
            ks = self._destroy(op, slots)
            slots = [sl for sl in slots if sl.pins]
            self._repair(slots, ks, cur.T)
            times = (np.array([sl.start for sl in slots]), cur.T)
        structure = tuple(sl.key() for sl in slots if sl.pins)
        known = {sl.key(): (sl.pos, sl.tree) for sl in slots if sl.pins and not sl.dirty}
        self.stats["by_operator"][op][0] += 1
        if structure == cur.structure and op not in ("retree", "swap"):
            return self._end(oi, 0.0)
        slots = [sl for sl in slots if sl.pins]
        keep = None if op == "retree" else self._window(slots, len(cur.structure))
        cand = self.ev.evaluate(structure, known, times, retree_below=self.best.T * (1 + RETREE_WITHIN),
                                keep=keep)
        if cand is None:
            return self._end(oi, 0.0)
        score = 0.0
        pol = self.on_best(cand) if cand.T < self.best.T - 1e-6 else None
        if pol is not None:
            self.best = self.cur = pol
            self.since_best = 0
            self.stats["new_best"] += 1
            self.stats["by_operator"][op][1] += 1
            score = SCORE_BEST
        elif cand.T < self.best.T - 1e-6:
            pass  # better on paper, but the verifier refused it: not accepted
        elif cand.T < cur.T - 1e-6:
            self.cur = cand
            self.stats["improved_current"] += 1
            score = SCORE_BETTER
        elif cand.T <= self.best.T * (1 + ACCEPT * (1 - (self.it % CYCLE) / CYCLE)):
            moved = abs(cand.T - cur.T) > 1e-6 * max(cur.T, 1.0)
            self.cur = cand
            self.stats["accepted"] += 1
            score = SCORE_ACCEPTED if moved else 0.0
        self._end(oi, score)

    def _window(self, slots: list[_Slot], S_old: int) -> list[Kept | None] | None:
        """Which stages keep their steps (window solve): those untouched by the move, and not next
        to a touched one (``WINDOW_PAD`` stages each way stay free); ``None`` if all are touched."""
        S = len(slots)
        touched = set()
        for i, sl in enumerate(slots):
            nxt = slots[(i + 1) % S]
            if sl.dirty or sl.old is None or nxt.old is None or nxt.old != (sl.old + 1) % S_old:
                touched.add(i)
        free = set()
        for i in touched:
            for d in range(-WINDOW_PAD, WINDOW_PAD + 1):
                free.add((i + d) % S)
        if len(free) >= S:
            return None
        return [None if i in free else self.cur.kept(slots[i].old) for i in range(S)]

    def _end(self, oi: int, score: float) -> None:
        self.scores[oi] += score
        self.since_best += 1
        if self.it % CYCLE == 0:
            self.cur = self.best
            self.stats["restarts"] += 1
        if self.mode != self.assignment and (self.since_best >= PHASE_STALL or self.it >= PHASE_MAX):
            self.mode = self.assignment
            self.stats["region_phase"] = self.it
            self.cur = self.best
        if self.it % SEGMENT == 0:
            used = self.uses > 0
            self.weights[used] = (1 - REACTION) * self.weights[used] + REACTION * self.scores[used] / self.uses[used]
            self.weights = np.where(self.weights > 0, np.maximum(self.weights, 0.05), 0.0)
            self.scores[:] = 0
            self.uses[:] = 0
