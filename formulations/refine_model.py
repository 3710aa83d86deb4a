"""The convex model of the refinement: rows, the model, its construction (:mod:`formulations.refine`).

Every constraint family of the refinement's convex problem (the module
docstring of :mod:`formulations.refine` states it) is one function here; the
two backends (:mod:`formulations.refine_backends`) read the same rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seamless.errors import InputError
from seamless.instance import Instance
from seamless.plan import StagePlan
from seamless.verify import DIST_TOL

__all__ = ["SpeedRows", "RangeRows", "LinearRows", "ConvexModel", "build_model", "served_positions", "speed_limit",
           "tree_in_range", "stage_separation", "NO_BOUND", "RANGE_MARGIN", "SPEED_EPS"]

NO_BOUND = 1e20  # Ipopt's infinity
RANGE_MARGIN = 1e-4
"""Metres by which the model shrinks every range (and widens ``d_safe``)."""
SPEED_EPS = 1e-4
"""Smoothing of the speed rows (m); see the module docstring."""

# -- the model --------------------------------------------------------------
@dataclass(frozen=True)
class SpeedRows:
    """Rows ``(||z_a - z_b||^2 + eps^2) / f - f <= 0`` (``f > 0``) in scaled units.

    ``z_p`` is the position of point ``p`` (point ``s M + m`` is UAV ``m`` at
    stage ``s``); ``f`` is the flight index, ``eps`` the smoothing (scaled).

    Attributes
    ----------
    a, b, f
        ``(n,)`` integer arrays.
    eps
        The smoothing ``epsilon / L``.
    what
        One short label per row, for people.
    """

    a: np.ndarray
    b: np.ndarray
    f: np.ndarray
    eps: float
    what: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.a)


@dataclass(frozen=True)
class RangeRows:
    """Rows ``||z_a - z_b||^2 <= hi`` in scaled units (point ``-1`` is the BS, the origin)."""

    a: np.ndarray
    b: np.ndarray
    hi: np.ndarray
    what: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.a)


@dataclass(frozen=True)
class LinearRows:
    """Rows ``u . (z_a - z_b) >= lo`` in scaled units (points as in :class:`RangeRows`)."""

    a: np.ndarray
    b: np.ndarray
    u: np.ndarray
    lo: np.ndarray
    what: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.a)


@dataclass(frozen=True)
class ConvexModel:
    """The refinement problem in scaled units, backend-neutral.

    Variables ``x = (z_0, ..., z_{SM-1}, f_0, ..., f_{S-1})``: point ``p = s M +
    m`` occupies ``x[2p], x[2p+1]``; flight ``s`` is ``x[2SM + s]``. The
    objective is ``sum tau_s + time_unit * sum f_s`` (s). Rows are ordered
    speed, range, linear.

    Attributes
    ----------
    num_stages, num_uavs
        ``S`` and ``M``.
    length_unit, time_unit
        ``L`` (m) and ``L / v_max`` (s).
    origin
        The BS (m): positions are ``origin + L z``.
    tau
        ``(S,)`` stage lengths (s).
    x0, lb, ub
        Start point and variable bounds (served positions have ``lb = ub``).
    speed, ranges, linear
        The rows.
    """

    num_stages: int
    num_uavs: int
    length_unit: float
    time_unit: float
    origin: np.ndarray
    tau: np.ndarray
    x0: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    speed: SpeedRows
    ranges: RangeRows
    linear: LinearRows

    @property
    def num_points(self) -> int:
        return self.num_stages * self.num_uavs

    @property
    def num_vars(self) -> int:
        return 2 * self.num_points + self.num_stages

    @property
    def num_rows(self) -> int:
        return len(self.speed) + len(self.ranges) + len(self.linear)

    def row_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(cl, cu)`` of the rows in order (speed, range, linear)."""
        ns, nr, nl = len(self.speed), len(self.ranges), len(self.linear)
        cl = np.concatenate([np.full(ns + nr, -NO_BOUND), self.linear.lo])
        cu = np.concatenate([np.zeros(ns), self.ranges.hi, np.full(nl, NO_BOUND)])
        return cl, cu

    def objective_seconds(self, x: np.ndarray) -> float:
        return float(self.tau.sum() + self.time_unit * x[2 * self.num_points :].sum())

    def positions(self, x: np.ndarray) -> np.ndarray:
        """``(S, M, 2)`` positions in metres."""
        z = np.asarray(x[: 2 * self.num_points], dtype=float).reshape(self.num_stages, self.num_uavs, 2)
        return self.origin + self.length_unit * z


def _point(s: int, m: int, M: int) -> int:
    return s * M + m


def _node_point(node: int, s: int, M: int) -> int:
    """Point of tree node ``node`` (0 = BS -> -1) at stage ``s``."""
    return -1 if node == 0 else _point(s, node - 1, M)


# -- input checks -------------------------------------------------------------
def _check_structure(instance: Instance, plan: StagePlan) -> None:
    """Raise :class:`InputError` for a stage plan that cannot be refined."""
    if not isinstance(plan, StagePlan):
        raise InputError("stage_plan", type(plan).__name__, "expected a StagePlan (docs/model.md section 6)")
    M, K = instance.num_uavs, instance.num_cps
    if not plan.stages:
        raise InputError("stages", (), "a stage plan needs at least one stage")
    for s, st in enumerate(plan.stages):
        if st.xy.shape != (M, 2):
            raise InputError(f"stages[{s}].xy", f"<shape {st.xy.shape}>", f"expected {M} positions (M, 2)")
        if not np.all(np.isfinite(st.xy)):
            raise InputError(f"stages[{s}].xy", st.xy.tolist(), "positions must be finite")
        at: dict[int, int] = {}
        for m, k in st.serve:
            if not 0 <= m < M:
                raise InputError(f"stages[{s}].serve", (m, k), f"no such UAV; UAVs are 0..{M - 1}")
            if not 0 <= k < K:
                raise InputError(f"stages[{s}].serve", (m, k), f"no such CP; CPs are 0..{K - 1}")
            if m in at and instance.cps[at[m]].xy != instance.cps[k].xy:
                raise InputError(
                    f"stages[{s}].serve", st.serve,
                    f"UAV {m} serves CPs {at[m]} and {k}, at different places, in one stage",
                )
            at[m] = k
        if not st.tree:
            raise InputError(
                f"stages[{s}].tree", (),
                f"no tree for the transition {s} -> {(s + 1) % len(plan.stages)}: refinement keeps "
                "every transition's spanning tree fixed, so every stage needs one (docs/model.md section 6)",
            )
        edges = set()
        for i, j in st.tree:
            if not (0 <= i <= M and 0 <= j <= M) or i == j:
                raise InputError(
                    f"stages[{s}].tree", st.tree,
                    f"edge ({i}, {j}) is not a link between two of the nodes 0 (BS) .. {M}",
                )
            edges.add((min(i, j), max(i, j)))
        if len(edges) != M or not _spans(M + 1, edges):
            raise InputError(
                f"stages[{s}].tree", st.tree,
                f"not a spanning tree of the BS and the {M} UAVs (nodes 0..{M}, {M} distinct edges)",
            )


def _spans(n: int, edges: set[tuple[int, int]]) -> bool:
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j in edges:
        parent[find(i)] = find(j)
    return len({find(a) for a in range(n)}) == 1


# -- constraint families ---------------------------------------------------------
def served_positions(instance: Instance, plan: StagePlan) -> dict[tuple[int, int], np.ndarray]:
    """Fixed positions: ``q_{m,s} = p_k`` for every served ``(m, k)`` at stage ``s``.

    The paper's eq. (26) with ``epsilon = 0`` (docs/model.md section 6). The model
    enforces it as equal lower and upper variable bounds, which Ipopt removes
    from the problem (``fixed_variable_treatment = make_parameter``).

    Returns
    -------
    dict
        ``(s, m) -> p_k`` (m).
    """
    cp = instance.cp_xy
    return {(s, m): cp[k] for s, st in enumerate(plan.stages) for m, k in st.serve}


def speed_limit(num_stages: int, num_uavs: int, eps: float) -> SpeedRows:
    """Rows ``sqrt(||q_{m,s+1} - q_{m,s}||^2 + eps^2) <= v_max f_s`` for every ``m, s`` (cyclic).

    Eq. (15) on the straight flight of transition ``s -> s+1``, with the
    synchronised arrival of eqs. (21)-(22): ``f_s`` bounds every UAV's
    flight time (docs/model.md section 6). Written in the convex, smooth form
    ``(||d||^2 + eps^2) / f_s - f_s <= 0`` on ``f_s > 0`` (module docstring);
    in scaled units ``v_max = 1``. The smoothing ``eps`` (scaled) restricts
    the exact cone by at most ``eps``. A one-stage plan has no flight and
    gets no row (its ``f_0`` goes to its bound 0).
    """
    S, M = num_stages, num_uavs
    a, b, f, what = [], [], [], []
    for s in range(S):
        t = (s + 1) % S
        if t == s:
            continue
        for m in range(M):
            a.append(_point(t, m, M)), b.append(_point(s, m, M)), f.append(s)
            what.append(f"speed: UAV {m}, flight {s} -> {t}")
    return SpeedRows(np.array(a, dtype=int), np.array(b, dtype=int), np.array(f, dtype=int), float(eps), tuple(what))


def tree_in_range(
    instance: Instance,
    plan: StagePlan,
    fixed: dict[tuple[int, int], np.ndarray],
    length_unit: float,
    margin: float = RANGE_MARGIN,
) -> RangeRows:
    """Rows ``||q_{i,t} - q_{j,t}||^2 <= (r_ij - margin)^2`` for every tree edge, ``t = s, s+1``.

    The backhaul of eqs. (11)-(13), discretised as in eqs. (19)-(20): by
    Proposition 1 (docs/model.md section 6) a transition keeps the backhaul at
    every instant when its tree's edges are in range at both of its ends.
    Node 0 is the BS (the origin), node ``m + 1`` UAV ``m``; ``r_ij`` is
    ``r_u2b`` on a BS edge, ``r_u2u`` otherwise, shrunk by ``margin`` (m).

    An edge whose two ends are both fixed (the BS or served CPs) is a
    constant: it gets no row if it is in range (to ``DIST_TOL``), and raises
    :class:`InputError` if not, since no refinement can mend it.
    """
    S, M = len(plan.stages), instance.num_uavs
    bs = np.asarray(instance.bs, dtype=float)
    a, b, hi, what, seen = [], [], [], [], set()
    for s, st in enumerate(plan.stages):
        for i, j in st.tree:
            i, j = min(i, j), max(i, j)
            r = instance.range_between(i, j)
            for t in (s, (s + 1) % S):
                if (t, i, j) in seen:
                    continue  # the same edge at the same stage from the neighbouring transition
                seen.add((t, i, j))
                ends = [bs if n == 0 else fixed.get((t, n - 1)) for n in (i, j)]
                if ends[0] is not None and ends[1] is not None:
                    d = float(np.linalg.norm(ends[0] - ends[1]))
                    if d > r + DIST_TOL:
                        raise InputError(
                            f"stages[{s}].tree", st.tree,
                            f"edge ({i}, {j}) joins two fixed points (the BS or served CPs) {d:.3f} m "
                            f"apart at stage {t}, beyond its range {r} m: no refinement can mend it",
                        )
                    continue
                a.append(_node_point(i, t, M)), b.append(_node_point(j, t, M))
                hi.append(((r - margin) / length_unit) ** 2)
                what.append(f"range: edge ({i}, {j}) of tree {s} at stage {t}")
    return RangeRows(np.array(a, dtype=int), np.array(b, dtype=int), np.array(hi, dtype=float), tuple(what))


def stage_separation(
    instance: Instance,
    plan: StagePlan,
    fixed: dict[tuple[int, int], np.ndarray],
    length_unit: float,
    margin: float = RANGE_MARGIN,
) -> LinearRows:
    """Rows ``(q_{i,s} - q_{j,s}) . u_{ij,s} >= d_safe + margin`` (``keep_d_safe``).

    Eq. (14) at the stage positions (the paper's eq. 27), linearised around
    the input positions ``qbar`` (served UAVs moved onto their CPs):
    ``u_{ij,s} = (qbar_{i,s} - qbar_{j,s}) / ||qbar_{i,s} - qbar_{j,s}||``. A
    convex restriction, since ``(q_i - q_j) . u <= ||q_i - q_j||``. Pairs with
    both UAVs at served CPs are constants and get no row (the verifier
    judges them). Two UAVs at the same input position give no direction:
    :class:`InputError`.
    """
    M = instance.num_uavs
    a, b, u, what = [], [], [], []
    for s, st in enumerate(plan.stages):
        q = np.array([fixed.get((s, m), st.xy[m]) for m in range(M)])
        for i in range(M):
            for j in range(i + 1, M):
                if (s, i) in fixed and (s, j) in fixed:
                    continue
                d = q[i] - q[j]
                n = float(np.linalg.norm(d))
                if n < 1e-9:
                    raise InputError(
                        f"stages[{s}].xy", st.xy.tolist(),
                        f"UAVs {i} and {j} are at the same position: the linearised d_safe row "
                        "(keep_d_safe) needs a direction between them",
                    )
                a.append(_point(s, i, M)), b.append(_point(s, j, M)), u.append(d / n)
                what.append(f"d_safe: UAVs {i}, {j} at stage {s}")
    lo = np.full(len(a), (instance.d_safe + margin) / length_unit)
    return LinearRows(np.array(a, dtype=int), np.array(b, dtype=int), np.array(u, dtype=float).reshape(-1, 2),
                      lo, tuple(what))


def build_model(
    instance: Instance,
    plan: StagePlan,
    *,
    keep_d_safe: bool = False,
    range_margin: float = RANGE_MARGIN,
    speed_eps: float = SPEED_EPS,
) -> ConvexModel:
    """The refinement problem of the module docstring, in scaled units.

    Raises
    ------
    InputError
        For a stage plan that cannot be refined (no stages, a missing or
        non-spanning tree, a tree edge between two fixed points out of range,
        conflicting served positions, coincident UAVs with ``keep_d_safe``).
    """
    _check_structure(instance, plan)
    S, M = len(plan.stages), instance.num_uavs
    L = max(instance.r_u2u, instance.r_u2b)
    origin = np.asarray(instance.bs, dtype=float)
    fixed = served_positions(instance, plan)

    q0 = np.array([[fixed.get((s, m), st.xy[m]) for m in range(M)] for s, st in enumerate(plan.stages)])
    z0 = (q0 - origin) / L  # (S, M, 2)
    eps = speed_eps / L
    f0 = np.sqrt(((np.roll(z0, -1, axis=0) - z0) ** 2).sum(axis=2) + eps**2).max(axis=1)
    n_pos = 2 * S * M
    lb = np.concatenate([np.full(n_pos, -NO_BOUND), np.zeros(S)])
    ub = np.full(n_pos + S, NO_BOUND)
    for (s, m), p in fixed.items():
        k = 2 * _point(s, m, M)
        lb[k : k + 2] = ub[k : k + 2] = (p - origin) / L
    linear = (
        stage_separation(instance, plan, fixed, L, range_margin)
        if keep_d_safe
        else LinearRows(np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2)), np.zeros(0))
    )
    return ConvexModel(
        num_stages=S,
        num_uavs=M,
        length_unit=L,
        time_unit=L / instance.v_max,
        origin=origin,
        tau=plan.hovers(instance),
        x0=np.concatenate([z0.reshape(-1), f0]),
        lb=lb,
        ub=ub,
        speed=speed_limit(S, M, eps),
        ranges=tree_in_range(instance, plan, fixed, L, range_margin),
        linear=linear,
    )
