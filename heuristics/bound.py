"""The paper's lower bound, eq. (28), certified (docs/model.md section 7).

``T_low = max_m T_m``, ``T_m = TSP_m / v_max + sum of hover over C_m``, where
``TSP_m`` is the shortest closed tour through the CPs of region ``m`` (zero for
one CP or none). It relaxes the backhaul and lets every UAV work alone, so it
bounds every plan with ``"region"`` assignment from below, P1's included, but
only if ``TSP_m`` is itself a proven lower bound on the tour: here it is the
exact solver's ``lower_bound`` (the optimum where proven with zero gap, else a
dual bound). A bound built that way is *certified*; ``tours_optimal`` says
whether every tour was also proven optimal, so that the bound is as tight as
eq. (28) allows. A heuristic tour never enters it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from heuristics.tsp import TourResult, solve_tsp
from seamless.instance import Instance
from seamless.method import Method, Options, Outcome, Progress, option, register

__all__ = ["UavBound", "LowerBound", "lower_bound", "region_tours", "BoundOptions", "TLow"]


@dataclass(frozen=True)
class UavBound:
    """``T_m`` of one UAV."""

    uav: int
    cps: tuple[int, ...]
    tour: tuple[int, ...]  # CP indices in the order of the best tour known
    tour_length: float  # m
    tour_lower_bound: float  # m, proven
    hover: float  # s
    t_tsp: float  # s, ``tour_lower_bound / v_max + hover``
    proven_optimal: bool


@dataclass(frozen=True)
class LowerBound:
    """``T_low`` with its per-UAV terms."""

    t_low: float
    slowest: int
    per_uav: tuple[UavBound, ...]
    certified: bool
    tours_optimal: bool

    def to_dict(self) -> dict:
        return {
            "t_low": self.t_low,
            "certified": self.certified,
            "tours_optimal": self.tours_optimal,
            "slowest_uav": self.slowest,
            "per_uav": [
                {
                    "uav": u.uav,
                    "num_cps": len(u.cps),
                    "t_tsp": u.t_tsp,
                    "tour_length": u.tour_length,
                    "tour_lower_bound": u.tour_lower_bound,
                    "hover": u.hover,
                    "proven_optimal": u.proven_optimal,
                }
                for u in self.per_uav
            ],
        }


def region_tours(instance: Instance, time_limit: float | None = None) -> list[tuple[list[int], TourResult | None]]:
    """Every UAV's CPs and the exact closed tour through them (``None`` if it owns none)."""
    out = []
    xy = instance.cp_xy
    for m in range(instance.num_uavs):
        cps = instance.cps_of(m)
        res = solve_tsp(points=xy[cps], time_limit=time_limit) if cps else None
        out.append((cps, res))
    return out


def lower_bound(instance: Instance, time_limit: float | None = None) -> LowerBound:
    """``T_low`` of eq. (28) from proven tour bounds."""
    per = []
    for m, (cps, res) in enumerate(region_tours(instance, time_limit)):
        hover = float(sum(instance.cps[k].hover for k in cps))
        if res is None:
            per.append(UavBound(m, (), (), 0.0, 0.0, 0.0, 0.0, True))
            continue
        per.append(
            UavBound(
                uav=m,
                cps=tuple(cps),
                tour=tuple(cps[i] for i in res.order),
                tour_length=res.length,
                tour_lower_bound=res.lower_bound,
                hover=hover,
                t_tsp=res.lower_bound / instance.v_max + hover,
                proven_optimal=res.proven_optimal,
            )
        )
    slowest = max(range(len(per)), key=lambda m: per[m].t_tsp)
    return LowerBound(
        t_low=per[slowest].t_tsp,
        slowest=slowest,
        per_uav=tuple(per),
        certified=True,  # every term is a proven bound (TourResult.lower_bound)
        tours_optimal=all(u.proven_optimal for u in per),
    )


@dataclass(frozen=True)
class BoundOptions(Options):
    """Options of ``seamless bound``."""

    time_limit: float | None = option(None, "time limit of each exact TSP solve (s); none: until proven optimal",
                                      above=0)


@register
class TLow(Method):
    """``T_low`` as a method: a certified lower bound for region assignment (P1 and P2)."""

    name = "bound"
    summary = "T_low of eq. (28): the per-UAV TSP bound, certified (region assignment)"
    command = "bound"
    options_type = BoundOptions

    def solve(self, instance: Instance, options: BoundOptions, progress: Progress) -> Outcome:
        t0 = time.perf_counter()
        lb = lower_bound(instance, time_limit=options.time_limit)
        progress.report(bound=lb.t_low if lb.certified else None, note="T_low")
        return Outcome(self.name, "ok" if lb.certified else "timeout",
                       "certified" if lb.certified else "uncertified",
                       lower_bound=lb.t_low if lb.certified else None, wall_s=time.perf_counter() - t0,
                       bound_problem="p1-region" if lb.certified else None,
                       info={"t_low": lb.t_low, "tours_optimal": lb.tours_optimal, **lb.to_dict()})
