"""Plans, the output of every method (docs/model.md sections 5 and 6).

A :class:`Plan` gives every UAV a closed, piecewise-linear, timed trajectory
and lists the collection intervals. A :class:`StagePlan` is the paper's
synchronised form (problem P2): a cyclic sequence of stages, each with every
UAV's position, the served ``(uav, cp)`` pairs and the spanning tree that keeps
the backhaul during the transition to the next stage. :meth:`StagePlan.to_plan`
turns it into a timed plan with the same completion time.

Reading a file that is not of this form, or that names a CP or UAV the
instance does not have, raises :class:`~seamless.errors.UnreadableInput`.
Whether a well-formed plan is *feasible* is the verifier's question
(:mod:`seamless.verify`), not this module's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from seamless.errors import UnreadableInput
from seamless.instance import Instance
from seamless.jsonio import at_most, integer, kind_of, mapping, number, point, read_json, write_json
from seamless.limits import MAX_LENGTH, MAX_TIME

__all__ = [
    "tree_paths",
    "Trajectory",
    "Collection",
    "Plan",
    "Stage",
    "StagePlan",
    "PlanTimes",
    "plan_times",
    "union_length",
    "step_collections",
    "plan_from_dict",
    "stage_plan_from_dict",
    "load_plan",
    "save_plan",
]

ASSIGNMENTS = ("region", "joint")


@dataclass(frozen=True)
class Trajectory:
    """A timed, piecewise-linear trajectory of one UAV.

    Attributes
    ----------
    t
        Knot times, ``(n,)``, starting at 0, never decreasing.
    xy
        Positions at the knots, ``(n, 2)``. Between knots the UAV moves in a
        straight line at constant speed.
    """

    t: np.ndarray
    xy: np.ndarray

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float).reshape(-1)
        xy = np.array(self.xy, dtype=float).reshape(-1, 2)
        t.setflags(write=False)
        xy.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xy", xy)
        if len(t) != len(xy):
            raise UnreadableInput("t", len(t), f"{len(t)} times but {len(xy)} points")
        if len(t) == 0:
            raise UnreadableInput("t", [], "a trajectory needs at least one knot")

    def position(self, time: float | np.ndarray) -> np.ndarray:
        """Position at ``time`` (clamped to the first and last knot)."""
        time = np.asarray(time, dtype=float)
        if len(self.t) == 1:
            return np.broadcast_to(self.xy[0], time.shape + (2,)).copy()
        # np.interp takes the last knot of equal times from the right, the
        # first from the left; either is a valid position at a jump-free knot.
        x = np.interp(time, self.t, self.xy[:, 0])
        y = np.interp(time, self.t, self.xy[:, 1])
        return np.stack([x, y], axis=-1)


@dataclass(frozen=True)
class Collection:
    """UAV ``uav`` collects the data of CP ``cp`` from ``start`` to ``end``."""

    uav: int
    cp: int
    start: float
    end: float


@dataclass(frozen=True)
class Plan:
    """A timed plan (docs/model.md section 5).

    Attributes
    ----------
    uavs
        One trajectory per UAV.
    collect
        The collection intervals.
    completion_time
        The mission completion time ``T`` the plan claims.
    method
        Name of the method that made it.
    assignment
        ``"region"`` or ``"joint"``.
    extra
        Other fields of the file, kept and ignored.
    """

    uavs: tuple[Trajectory, ...]
    collect: tuple[Collection, ...]
    completion_time: float
    method: str = "unknown"
    assignment: str = "region"
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of docs/model.md section 5."""
        out: dict[str, Any] = dict(self.extra)
        out.update(
            method=self.method,
            assignment=self.assignment,
            uavs=[{"t": tr.t.tolist(), "xy": tr.xy.tolist()} for tr in self.uavs],
            collect=[
                {"uav": c.uav, "cp": c.cp, "start": c.start, "end": c.end} for c in self.collect
            ],
            completion_time=self.completion_time,
        )
        return out


@dataclass(frozen=True)
class Stage:
    """One stage of a stage plan (docs/model.md section 6).

    Attributes
    ----------
    xy
        Every UAV's position ``q_{m,s}``, ``(M, 2)``.
    serve
        The served ``(uav, cp)`` pairs; empty for a motion-only stage.
    tree
        Edges ``(i, j)`` of the spanning tree kept in range during the
        transition to the next stage; node 0 is the BS, node ``m + 1`` UAV ``m``.
    """

    xy: np.ndarray
    serve: tuple[tuple[int, int], ...] = ()
    tree: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        xy = np.array(self.xy, dtype=float).reshape(-1, 2)
        xy.setflags(write=False)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "serve", tuple((int(m), int(k)) for m, k in self.serve))
        object.__setattr__(self, "tree", tuple((int(i), int(j)) for i, j in self.tree))


@dataclass(frozen=True)
class StagePlan:
    """A synchronised stage plan, the paper's P2 (docs/model.md section 6).

    Stage ``s`` lasts ``tau_s = max hover of its served CPs`` (0 for a
    motion-only stage); every served pair starts collecting with the stage.
    Then all UAVs fly straight to stage ``s + 1`` (cyclically), arriving
    together after ``f_s = max_m ||q_{m,s+1} - q_{m,s}|| / v_max``.
    ``T = sum tau_s + sum f_s``.
    """

    stages: tuple[Stage, ...]
    method: str = "unknown"
    assignment: str = "region"
    extra: Mapping[str, Any] = field(default_factory=dict)

    def hovers(self, instance: Instance) -> np.ndarray:
        """``tau_s`` of every stage (eq. 25)."""
        return np.array(
            [max((instance.cps[k].hover for _, k in st.serve), default=0.0) for st in self.stages]
        )

    def flights(self, instance: Instance) -> np.ndarray:
        """``f_s`` of every transition ``s -> s+1`` (eqs. 21-22), the last one closing."""
        S = len(self.stages)
        out = np.zeros(S)
        for s in range(S):
            a, b = self.stages[s].xy, self.stages[(s + 1) % S].xy
            out[s] = float(np.max(np.linalg.norm(b - a, axis=1))) / instance.v_max if len(a) else 0.0
        return out

    def completion_time(self, instance: Instance) -> float:
        """``T = sum tau_s + sum f_s``."""
        return float(self.hovers(instance).sum() + self.flights(instance).sum())

    def to_plan(self, instance: Instance) -> Plan:
        """The timed plan of this stage plan, with the same completion time."""
        M = instance.num_uavs
        tau, fly = self.hovers(instance), self.flights(instance)
        times: list[float] = []
        points: list[list[np.ndarray]] = [[] for _ in range(M)]
        collect: list[Collection] = []
        now = 0.0

        def knot(t: float, s: int) -> None:
            if times and t == times[-1]:
                return  # a zero-length hover or flight adds no knot
            times.append(t)
            for m in range(M):
                points[m].append(self.stages[s].xy[m])

        for s, st in enumerate(self.stages):
            knot(now, s)
            for m, k in st.serve:
                collect.append(Collection(m, k, now, now + instance.cps[k].hover))
            now += float(tau[s])
            knot(now, s)
            now += float(fly[s])
        knot(now, 0)  # the closing flight ends where stage 1 starts (eq. 16)
        uavs = tuple(
            Trajectory(np.array(times), np.array(points[m]).reshape(-1, 2)) for m in range(M)
        )
        return Plan(
            uavs=uavs,
            collect=tuple(collect),
            completion_time=now,
            method=self.method,
            assignment=self.assignment,
            extra={"from_stage_plan": True, **dict(self.extra)},
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of docs/model.md section 6."""
        out: dict[str, Any] = dict(self.extra)
        out.update(
            method=self.method,
            assignment=self.assignment,
            stages=[
                {
                    "xy": st.xy.tolist(),
                    "serve": [list(p) for p in st.serve],
                    "tree": [list(e) for e in st.tree],
                }
                for st in self.stages
            ],
        )
        return out


@dataclass(frozen=True)
class PlanTimes:
    """How a plan's completion time splits.

    ``hover_time`` is the time during which some UAV collects (the measure of
    the union of the collection intervals); ``flight_time`` is the rest.
    """

    completion_time: float
    hover_time: float
    flight_time: float


def union_length(spans: Sequence[tuple[float, float]]) -> float:
    """Total length of the union of closed intervals ``(a, b)``."""
    total, cur_a, cur_b = 0.0, 0.0, None
    for a, b in sorted(spans):
        if cur_b is None or a > cur_b:
            if cur_b is not None:
                total += cur_b - cur_a
            cur_a, cur_b = a, b
        else:
            cur_b = max(cur_b, b)
    return total + (cur_b - cur_a if cur_b is not None else 0.0)


def step_collections(collect: np.ndarray, t: np.ndarray) -> tuple[Collection, ...]:
    """The collections of a step plan: ``collect[n, m]`` is the CP UAV ``m`` collects in step ``n`` (-1: none),
    ``t`` the ``L + 1`` knot times; each run of steps with one CP is one collection, empty runs dropped,
    sorted by start and UAV."""
    L, M = collect.shape
    out: list[Collection] = []
    for m in range(M):
        n = 0
        while n < L:
            k = int(collect[n, m])
            if k < 0:
                n += 1
                continue
            n0 = n
            while n < L and int(collect[n, m]) == k:
                n += 1
            if t[n] > t[n0]:
                out.append(Collection(m, k, float(t[n0]), float(t[n])))
    out.sort(key=lambda c: (c.start, c.uav))
    return tuple(out)


def plan_times(plan: Plan) -> PlanTimes:
    """Split a plan's completion time into collecting and other time."""
    T = max(float(tr.t[-1]) for tr in plan.uavs)
    busy = union_length([(c.start, c.end) for c in plan.collect if c.end > c.start])
    return PlanTimes(completion_time=T, hover_time=busy, flight_time=T - busy)


# -- reading ----------------------------------------------------------------
def _assignment(data: Mapping[str, Any]) -> str:
    a = data.get("assignment", "region")
    if a not in ASSIGNMENTS:
        raise UnreadableInput("assignment", a, "expected 'region' or 'joint'")
    return a


def _uav(value: Any, field: str, instance: Instance) -> int:
    m = integer(value, field, UnreadableInput)
    if not 0 <= m < instance.num_uavs:
        raise UnreadableInput(field, value, f"no such UAV; the instance has 0..{instance.num_uavs - 1}")
    return m


def _cp(value: Any, field: str, instance: Instance) -> int:
    k = integer(value, field, UnreadableInput)
    if not 0 <= k < instance.num_cps:
        raise UnreadableInput(field, value, f"no such CP; the instance has 0..{instance.num_cps - 1}")
    return k


def _list(value: Any, field: str, what: str) -> list:
    if not isinstance(value, list):
        raise UnreadableInput(field, value, f"expected a list of {what}")
    return value


def _points(value: Any, field: str) -> np.ndarray:
    out = []
    for i, p in enumerate(_list(value, field, "points")):
        x, y = point(p, f"{field}[{i}]", UnreadableInput)
        out.append((at_most(x, MAX_LENGTH, f"{field}[{i}][0]", "m", UnreadableInput),
                    at_most(y, MAX_LENGTH, f"{field}[{i}][1]", "m", UnreadableInput)))
    return np.array(out, dtype=float).reshape(-1, 2)


def _time(value: Any, field: str) -> float:
    return at_most(number(value, field, UnreadableInput), MAX_TIME, field, "s", UnreadableInput)


def _pairs(value: Any, field: str, what: str) -> list[tuple[int, int]]:
    """A list of integer pairs (``serve``, ``tree``), unchecked against the instance."""
    out = []
    for i, pair in enumerate(_list(value, field, f"{what} pairs")):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise UnreadableInput(f"{field}[{i}]", pair, f"expected {what}")
        out.append((integer(pair[0], f"{field}[{i}][0]", UnreadableInput),
                    integer(pair[1], f"{field}[{i}][1]", UnreadableInput)))
    return out


def _not_a_plan(data: Mapping[str, Any], where: str) -> None:
    kind = kind_of(data)
    if "uavs" not in data and "stages" not in data and kind is not None:
        raise UnreadableInput("plan", where, f"looks like {kind}, not a plan (docs/model.md sections 5 and 6)")


def plan_from_dict(data: Any, instance: Instance, where: str = "the plan") -> Plan:
    """Read a timed plan, checking its form against ``instance``."""
    data = mapping(data, "plan", UnreadableInput)
    _not_a_plan(data, where)
    if "uavs" not in data:
        raise UnreadableInput("uavs", None, "a plan needs 'uavs' (or 'stages' for a stage plan)")
    raw_uavs = data["uavs"]
    if not isinstance(raw_uavs, list):
        raise UnreadableInput("uavs", raw_uavs, "expected a list of trajectories")
    if len(raw_uavs) != instance.num_uavs:
        raise UnreadableInput(
            "uavs", f"<{len(raw_uavs)} trajectories>", f"the instance has {instance.num_uavs} UAVs"
        )
    uavs = []
    for m, raw in enumerate(raw_uavs):
        raw = mapping(raw, f"uavs[{m}]", UnreadableInput)
        if "t" not in raw or "xy" not in raw:
            raise UnreadableInput(f"uavs[{m}]", dict(raw), "a trajectory needs 't' and 'xy'")
        times = _list(raw["t"], f"uavs[{m}].t", "times")
        t = np.array([_time(x, f"uavs[{m}].t[{i}]") for i, x in enumerate(times)], dtype=float)
        xy = _points(raw["xy"], f"uavs[{m}].xy")
        if len(t) != len(xy):
            raise UnreadableInput(f"uavs[{m}].t", f"<{len(t)} times>", f"but {len(xy)} points in xy")
        if len(t) == 0:
            raise UnreadableInput(f"uavs[{m}].t", [], "a trajectory needs at least one knot")
        uavs.append(Trajectory(t, xy))
    collect = []
    for i, raw in enumerate(_list(data.get("collect", []), "collect", "intervals")):
        raw = mapping(raw, f"collect[{i}]", UnreadableInput)
        for key in ("uav", "cp", "start", "end"):
            if key not in raw:
                raise UnreadableInput(f"collect[{i}].{key}", None, "required field is missing")
        start = _time(raw["start"], f"collect[{i}].start")
        end = _time(raw["end"], f"collect[{i}].end")
        if end < start:
            raise UnreadableInput(f"collect[{i}].end", end, f"ends before it starts ({start})")
        collect.append(
            Collection(
                _uav(raw["uav"], f"collect[{i}].uav", instance),
                _cp(raw["cp"], f"collect[{i}].cp", instance),
                start,
                end,
            )
        )
    if "completion_time" in data:
        T = _time(data["completion_time"], "completion_time")
    else:
        T = float(max(tr.t[-1] for tr in uavs))
    known = ("method", "assignment", "uavs", "collect", "completion_time")
    return Plan(
        uavs=tuple(uavs),
        collect=tuple(collect),
        completion_time=T,
        method=str(data.get("method", "unknown")),
        assignment=_assignment(data),
        extra={k: v for k, v in data.items() if k not in known},
    )


def stage_plan_from_dict(data: Any, instance: Instance, where: str = "the plan") -> StagePlan:
    """Read a stage plan, checking its form against ``instance``."""
    data = mapping(data, "plan", UnreadableInput)
    _not_a_plan(data, where)
    raw_stages = data.get("stages")
    if not isinstance(raw_stages, list) or not raw_stages:
        raise UnreadableInput("stages", raw_stages, "expected a non-empty list of stages")
    M = instance.num_uavs
    stages = []
    for s, raw in enumerate(raw_stages):
        raw = mapping(raw, f"stages[{s}]", UnreadableInput)
        if "xy" not in raw:
            raise UnreadableInput(f"stages[{s}].xy", None, "required field is missing")
        xy = _points(raw["xy"], f"stages[{s}].xy")
        if len(xy) != M:
            raise UnreadableInput(f"stages[{s}].xy", f"<{len(xy)} points>", f"the instance has {M} UAVs")
        at = f"stages[{s}]"
        serve = _pairs(raw.get("serve", []), f"{at}.serve", "[uav, cp]")
        for i, (m, k) in enumerate(serve):
            _uav(m, f"{at}.serve[{i}][0]", instance)
            _cp(k, f"{at}.serve[{i}][1]", instance)
        tree = _pairs(raw.get("tree", []), f"{at}.tree", "[node, node]")
        for i, edge in enumerate(tree):
            if not all(0 <= node <= M for node in edge):
                raise UnreadableInput(f"{at}.tree[{i}]", list(edge), f"no such node; nodes are 0 (BS) to {M}")
        stages.append(Stage(xy=xy, serve=tuple(serve), tree=tuple(tree)))
    known = ("method", "assignment", "stages", "completion_time")
    return StagePlan(
        stages=tuple(stages),
        method=str(data.get("method", "unknown")),
        assignment=_assignment(data),
        extra={k: v for k, v in data.items() if k not in known},
    )


def load_plan(path: str | Path, instance: Instance) -> Plan | StagePlan:
    """Read a timed plan or a stage plan file (told apart by ``stages``)."""
    data = read_json(path, UnreadableInput)
    if isinstance(data, Mapping) and "stages" in data:
        return stage_plan_from_dict(data, instance, where=str(path))
    return plan_from_dict(data, instance, where=str(path))


def save_plan(plan: Plan | StagePlan, path: str | Path, flag: str | None = None) -> None:
    """Write a plan or stage plan file (atomically; ``flag`` names the option in errors)."""
    write_json(plan.to_dict(), path, flag)


def tree_paths(edges, num_uavs: int) -> list[list[tuple[int, int]]] | None:
    """Every UAV's path to the BS in a backhaul tree, or ``None`` if the tree does not span.

    Nodes are the BS (``0``) and the UAVs ``1..M`` (docs/model.md section 6); ``edges``
    are unordered pairs. ``out[o]`` lists the edges ``(parent, child)`` from UAV
    ``o + 1`` up to the BS, so a flow from the BS to every UAV runs along them.
    """
    adj: dict[int, list[int]] = {}
    for i, j in edges:
        adj.setdefault(i, []).append(j)
        adj.setdefault(j, []).append(i)
    parent: dict[int, int | None] = {0: None}
    order = [0]
    for v in order:
        for w in adj.get(v, []):
            if w not in parent:
                parent[w] = v
                order.append(w)
    if len(parent) != num_uavs + 1 or any(v not in parent for v in range(num_uavs + 1)):
        return None
    out = []
    for o in range(1, num_uavs + 1):
        path, v = [], o
        while parent[v] is not None:
            path.append((parent[v], v))
            v = parent[v]
        out.append(path)
    return out
