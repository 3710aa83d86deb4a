"""Figures (matplotlib, PNG): a scenario and a plan.

``plot_scenario`` draws the SNs coloured by cluster, the CPs, the region rings
and the BS; ``plot_plan`` draws every UAV's trajectory over the CPs and rings,
with the backhaul links in range at chosen instants.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from seamless.instance import Instance  # noqa: E402
from seamless.outputs import write_output  # noqa: E402
from seamless.plan import Plan, StagePlan  # noqa: E402
from seamless.regions import ring_radii  # noqa: E402

__all__ = ["plot_scenario", "plot_plan", "backhaul_edges", "png_writer", "close", "save"]

UAV_COLOURS = plt.get_cmap("tab10").colors


def _visible_arc(center: tuple[float, float], r: float,
                 extent: tuple[float, float, float, float]) -> np.ndarray | None:
    """The part of the circle ``(center, r)`` that can cross the view, as a polyline, or ``None``.

    Only the angles under which the view is seen from the centre are sampled,
    at steps of a thousandth of the view: a ring of a million times the view's
    size costs what a ring of its size does (matplotlib dashes a whole circle
    patch, which at 1e9 m around a 1 km view never finished).
    """
    x0, x1, y0, y1 = extent
    cx, cy = center
    near = np.hypot(min(max(cx, x0), x1) - cx, min(max(cy, y0), y1) - cy)
    corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]]) - (cx, cy)
    if not near <= r <= np.max(np.hypot(corners[:, 0], corners[:, 1])):
        return None  # the ring misses the view
    if near == 0:  # the centre is in view: all around
        a0, a1 = 0.0, 2 * np.pi
    else:  # the view lies within less than half a turn
        mid = np.arctan2(0.5 * (y0 + y1) - cy, 0.5 * (x0 + x1) - cx)
        rel = (np.arctan2(corners[:, 1], corners[:, 0]) - mid + np.pi) % (2 * np.pi) - np.pi
        a0, a1 = mid + rel.min(), mid + rel.max()
    step = max(x1 - x0, y1 - y0) / 1000
    n = int(min(max(np.ceil(r * (a1 - a0) / step), 64), 20_000)) + 1
    a = np.linspace(a0, a1, n)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def _rings(ax: Axes, instance: Instance, extent: tuple[float, float, float, float]) -> None:
    bs = instance.bs
    for m, r in enumerate(ring_radii(instance.num_uavs, instance.r_u2b, instance.r_u2u)):
        arc = _visible_arc(bs, r, extent)
        if arc is None:
            continue
        ax.plot(arc[:, 0], arc[:, 1], ls="--", lw=0.8, color="0.45", zorder=1)
        ang = np.deg2rad(40 + 8 * m)
        ax.annotate(
            f"R{m + 1}", (bs[0] + (r - 0.5 * instance.r_u2u) * np.cos(ang), bs[1] + (r - 0.5 * instance.r_u2u) * np.sin(ang)),
            color="0.35", fontsize=8, ha="center",
        )
    ax.plot(*bs, marker="^", ms=11, color="k", zorder=5, label="BS")
    x0, x1, y0, y1 = extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _extent(instance: Instance, *clouds: np.ndarray, pad: float = 0.04) -> tuple[float, float, float, float]:
    pts = np.vstack([np.asarray(instance.bs, float)[None, :], instance.cp_xy] + [c.reshape(-1, 2) for c in clouds])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = max(hi - lo) if len(pts) > 1 else 1000.0
    span = span or 1000.0
    return lo[0] - pad * span, hi[0] + pad * span, lo[1] - pad * span, hi[1] + pad * span


def plot_scenario(sns_xy: np.ndarray, labels: np.ndarray, instance: Instance, ax: Axes | None = None,
                  title: str | None = None) -> Axes:
    """SNs coloured by cluster, CPs, region rings and the BS."""
    ax = ax or plt.figure(figsize=(6.4, 6.4)).add_subplot()
    cmap = plt.get_cmap("tab20")
    ax.scatter(sns_xy[:, 0], sns_xy[:, 1], s=4, c=[cmap(int(k) % 20) for k in labels], zorder=2)
    cps = instance.cp_xy
    ax.scatter(cps[:, 0], cps[:, 1], marker="x", s=40, c="k", lw=1.4, zorder=4, label="CP")
    _rings(ax, instance, _extent(instance, sns_xy))
    ax.set_title(title or f"{instance.num_cps} CPs, {instance.num_uavs} UAVs")
    ax.legend(loc="upper right", fontsize=8)
    return ax


def backhaul_edges(instance: Instance, uav_xy: np.ndarray) -> list[tuple[int, int]]:
    """A BFS tree of in-range links from the BS (node 0) at one instant.

    Node ``m + 1`` is UAV ``m``. UAVs the BS cannot reach are left out.
    """
    nodes = np.vstack([np.asarray(instance.bs, float)[None, :], uav_xy])
    n = len(nodes)
    seen, order, edges = {0}, [0], []
    while order:
        i = order.pop(0)
        for j in range(1, n):
            if j not in seen and np.linalg.norm(nodes[i] - nodes[j]) <= instance.range_between(i, j) + 1e-3:
                seen.add(j)
                order.append(j)
                edges.append((i, j))
    return edges


def plot_plan(instance: Instance, plan: Plan | StagePlan, ax: Axes | None = None,
              times: Sequence[float] | None = None, sns_xy: np.ndarray | None = None,
              title: str | None = None) -> Axes:
    """Every UAV's trajectory, the CPs and, at ``times``, the backhaul links.

    ``times`` defaults to three instants spread over the mission.
    """
    if isinstance(plan, StagePlan):
        plan = plan.to_plan(instance)
    ax = ax or plt.figure(figsize=(6.4, 6.4)).add_subplot()
    T = max(float(tr.t[-1]) for tr in plan.uavs)
    if sns_xy is not None:
        ax.scatter(sns_xy[:, 0], sns_xy[:, 1], s=2, c="0.8", zorder=1)
    cps = instance.cp_xy
    owner = instance.owner
    ax.scatter(cps[:, 0], cps[:, 1], marker="o", s=28, facecolors="none",
               edgecolors=[UAV_COLOURS[m % 10] for m in owner], lw=1.2, zorder=4)
    paths = []
    for m, tr in enumerate(plan.uavs):
        col = UAV_COLOURS[m % 10]
        ax.plot(tr.xy[:, 0], tr.xy[:, 1], "-", color=col, lw=1.4, zorder=3, label=f"UAV {m}")
        ax.plot(*tr.xy[0], marker="s", ms=5, color=col, zorder=5)
        paths.append(tr.xy)
    times = list(times) if times is not None else [T * f for f in (0.2, 0.5, 0.8)]
    for n, t in enumerate(times):
        pos = np.array([tr.position(t) for tr in plan.uavs])
        nodes = np.vstack([np.asarray(instance.bs, float)[None, :], pos])
        for i, j in backhaul_edges(instance, pos):
            ax.plot(*zip(nodes[i], nodes[j]), ":", color="0.2", lw=0.9, zorder=2)
        ax.scatter(pos[:, 0], pos[:, 1], marker="D", s=22, c="0.15", zorder=6,
                   label="UAVs and links at t = " + ", ".join(f"{x:.0f}" for x in times) + " s" if n == 0 else None)
    _rings(ax, instance, _extent(instance, *paths, *(sns_xy,) if sns_xy is not None else ()))
    ax.set_title(title or f"{plan.method}: T = {T:.1f} s")
    ax.legend(loc="upper right", fontsize=7)
    return ax


def png_writer(ax: Axes) -> Callable[[BinaryIO], None]:
    """Content for :func:`seamless.outputs.write_outputs`: the figure of ``ax`` as PNG."""

    def write(f: BinaryIO) -> None:
        ax.figure.tight_layout()
        ax.figure.savefig(f, format="png", dpi=130)

    return write


def close(ax: Axes) -> None:
    """Free the figure of ``ax``."""
    plt.close(ax.figure)


def save(ax: Axes, path: str | Path, flag: str | None = None) -> None:
    """Write the figure of ``ax`` as PNG (atomically) and close it."""
    try:
        write_output(path, png_writer(ax), flag)
    finally:
        close(ax)
