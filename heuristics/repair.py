"""Repair of ``d_safe`` broken mid-transition in a stage plan (docs/model.md section 8).

Two UAVs flying straight in step can pass closer than ``d_safe`` although they
are far enough apart at both stages: the verifier finds the instant ``t*`` and
the pair. The repair splits that transition with a *motion-only* stage (docs/model.md
section 6): every UAV goes where it would be at ``t*``, the pair pushed apart
along the line between them (which at the closest approach is perpendicular to
their relative motion) to ``d_safe`` plus a margin; then, walking the
transition's tree from the BS, each UAV is moved to the nearest point within
range of its parent and ``d_safe`` from all placed before it. The tree is thus
in range at the new stage as at both old ones, so the backhaul holds on both
halves (Proposition 1). This repeats until the verifier finds no separation
violation or a round limit is hit.
"""

from __future__ import annotations

import math

import numpy as np

from heuristics.base import PlanningError
from heuristics.geometry import Annulus, closest_point
from seamless.instance import Instance
from seamless.plan import Stage, StagePlan
from seamless.verify import verify

__all__ = ["repair_separation"]

MARGIN = 1.0  # m beyond d_safe at the new stage


def _stage_at(plan: StagePlan, instance: Instance, t: float) -> tuple[int, float] | None:
    """Transition index ``s`` and the fraction of it flown at time ``t``; ``None`` during a hover."""
    tau, fly = plan.hovers(instance), plan.flights(instance)
    now = 0.0
    for s in range(len(plan.stages)):
        if t < now + tau[s] - 1e-9:
            return None
        now += tau[s]
        if t <= now + fly[s] or s == len(plan.stages) - 1:
            return (s, min(max((t - now) / fly[s], 0.0), 1.0)) if fly[s] > 0 else None
        now += fly[s]
    return None


def _split(plan: StagePlan, instance: Instance, s: int, lam: float, pair: tuple[int, int]) -> StagePlan:
    S = len(plan.stages)
    a, b = plan.stages[s], plan.stages[(s + 1) % S]
    target = (1 - lam) * a.xy + lam * b.xy
    i, j = pair
    d = target[j] - target[i]
    n = float(np.hypot(*d))
    if n < 1e-9:
        rel = (b.xy[j] - a.xy[j]) - (b.xy[i] - a.xy[i])
        u = np.array([-rel[1], rel[0]]) / max(float(np.hypot(*rel)), 1e-12)
    else:
        u = d / n
    gap = instance.d_safe + MARGIN - n
    if gap > 0:
        target[i] -= 0.5 * gap * u
        target[j] += 0.5 * gap * u
    tree = a.tree
    if not tree:
        raise PlanningError(f"cannot repair transition {s}: the stage plan carries no tree")
    adj: dict[int, list[int]] = {}
    for x, y in tree:
        adj.setdefault(x, []).append(y)
        adj.setdefault(y, []).append(x)
    bs = np.asarray(instance.bs, float)
    pos: dict[int, np.ndarray] = {0: bs}
    order = [0]
    for node in order:
        for child in adj.get(node, []):
            if child in pos:
                continue
            m = child - 1
            parent = pos[node]
            sets = [Annulus(tuple(parent), 0.0 if node == 0 else instance.d_safe, instance.range_between(node, child))]
            sets += [Annulus(tuple(q), instance.d_safe, math.inf) for k, q in pos.items() if k != 0 and k != node]
            q = closest_point(target[m], sets)
            if q is None:
                raise PlanningError(f"cannot repair transition {s}: no place for UAV {m} at the new stage")
            pos[child] = q
            order.append(child)
    if len(pos) != instance.num_uavs + 1:
        raise PlanningError(f"cannot repair transition {s}: its tree does not span the UAVs")
    mid = Stage(np.array([pos[m + 1] for m in range(instance.num_uavs)]), (), tree)
    stages = list(plan.stages)
    stages.insert(s + 1, mid)
    return StagePlan(tuple(stages), plan.method, plan.assignment, plan.extra)


def repair_separation(instance: Instance, plan: StagePlan, max_rounds: int = 30) -> tuple[StagePlan, int]:
    """Split transitions until no pair breaks ``d_safe`` mid-flight.

    Returns the repaired plan and the number of stages added. Raises
    :class:`PlanningError` if the round limit is reached.
    """
    for rounds in range(max_rounds + 1):
        report = verify(instance, plan)
        bad = [v for v in report.violations if v.kind == "separation"]
        if not bad:
            return plan, rounds
        if rounds == max_rounds:
            break
        v = bad[0]
        where = _stage_at(plan, instance, v.t)
        if where is None:
            raise PlanningError(f"d_safe broken at a stage, not in flight: {v.detail}")
        plan = _split(plan, instance, where[0], where[1], (v.uavs[0], v.uavs[1]))
    raise PlanningError(f"d_safe still broken after {max_rounds} repairs ({bad[0].detail})")
