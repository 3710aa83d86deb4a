"""The CP instance: the input of every planner and formulation (MODEL.md section 4).

An instance holds the collection points (CPs) with their hover times and
region owners, the BS, the number of UAVs, the two backhaul ranges, the speed
limit and the safety distance. It is immutable; ``cps[k].uav`` is always set
(computed by the region division when a file leaves it out).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from seamless.errors import InputError
from seamless.jsonio import integer, mapping, number, point, read_json, write_json
from seamless.regions import reach, region_index

__all__ = ["CP", "Instance", "load_instance", "save_instance", "instance_from_dict"]

_KNOWN = ("name", "bs", "num_uavs", "r_u2u", "r_u2b", "v_max", "d_safe", "cps", "source")


@dataclass(frozen=True)
class CP:
    """A collection point.

    Attributes
    ----------
    xy
        Horizontal position ``p_k`` (m).
    hover
        Hover time ``T_k^h`` of eq. (5) (s).
    uav
        Region owner, 0-based (eq. 18).
    """

    xy: tuple[float, float]
    hover: float
    uav: int


@dataclass(frozen=True)
class Instance:
    """A CP instance (MODEL.md section 4).

    Attributes
    ----------
    name
        Free-form name.
    bs
        BS position ``q_0`` (m).
    num_uavs
        Number of UAVs ``M``.
    r_u2u, r_u2b
        Horizontal UAV-UAV and UAV-BS ranges (m).
    v_max
        Speed limit (m/s).
    d_safe
        Minimum separation between UAVs (m).
    cps
        The CPs, numbered from 0 in this order.
    source
        How the instance was made (generator, seed, parameters), or ``None``.
    extra
        Other top-level fields of the file, kept and ignored.
    """

    name: str
    bs: tuple[float, float]
    num_uavs: int
    r_u2u: float
    r_u2b: float
    v_max: float
    d_safe: float
    cps: tuple[CP, ...]
    source: Mapping[str, Any] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.num_uavs < 1:
            raise InputError("num_uavs", self.num_uavs, "at least one UAV is needed")
        for name in ("r_u2u", "r_u2b", "v_max"):
            if not getattr(self, name) > 0:
                raise InputError(name, getattr(self, name), "must be positive")
        if not self.d_safe >= 0:
            raise InputError("d_safe", self.d_safe, "must be non-negative")
        outer = reach(self.num_uavs, self.r_u2b, self.r_u2u)
        for k, cp in enumerate(self.cps):
            if not cp.hover >= 0:
                raise InputError(f"cps[{k}].hover", cp.hover, "must be non-negative")
            d = float(np.hypot(cp.xy[0] - self.bs[0], cp.xy[1] - self.bs[1]))
            if d > outer + 1e-9:
                raise InputError(
                    f"cps[{k}].xy",
                    list(cp.xy),
                    f"{d:.3f} m from the BS, beyond the reach {outer:.3f} m of the region "
                    f"rings of {self.num_uavs} UAVs (r_u2b + (num_uavs - 1) r_u2u)",
                )
            if not 0 <= cp.uav < self.num_uavs:
                raise InputError(
                    f"cps[{k}].uav", cp.uav, f"no such UAV; UAVs are 0..{self.num_uavs - 1}"
                )

    # -- derived data -------------------------------------------------------
    @property
    def num_cps(self) -> int:
        """Number of CPs ``K``."""
        return len(self.cps)

    @property
    def cp_xy(self) -> np.ndarray:
        """CP positions as a ``(K, 2)`` array."""
        return np.array([cp.xy for cp in self.cps], dtype=float).reshape(-1, 2)

    @property
    def hover(self) -> np.ndarray:
        """Hover times as a ``(K,)`` array."""
        return np.array([cp.hover for cp in self.cps], dtype=float)

    @property
    def owner(self) -> np.ndarray:
        """Region owner of every CP as a ``(K,)`` array."""
        return np.array([cp.uav for cp in self.cps], dtype=int)

    def cps_of(self, uav: int) -> list[int]:
        """Indices of the CPs that ``uav`` owns, in instance order."""
        return [k for k, cp in enumerate(self.cps) if cp.uav == uav]

    def range_between(self, i: int, j: int) -> float:
        """Range of the link between nodes ``i`` and ``j`` (node 0 is the BS)."""
        return self.r_u2b if 0 in (i, j) else self.r_u2u

    # -- JSON ---------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form of MODEL.md section 4."""
        out: dict[str, Any] = dict(self.extra)
        out.update(
            name=self.name,
            bs=list(self.bs),
            num_uavs=self.num_uavs,
            r_u2u=self.r_u2u,
            r_u2b=self.r_u2b,
            v_max=self.v_max,
            d_safe=self.d_safe,
            cps=[{"xy": list(cp.xy), "hover": cp.hover, "uav": cp.uav} for cp in self.cps],
        )
        if self.source is not None:
            out["source"] = dict(self.source)
        return out


def instance_from_dict(data: Any) -> Instance:
    """Build and validate an instance from its JSON form.

    A CP without ``uav`` gets its region owner by eq. (18).
    """
    data = mapping(data, "instance")
    for key in ("bs", "num_uavs", "r_u2u", "r_u2b", "v_max", "d_safe", "cps"):
        if key not in data:
            raise InputError(key, None, "required field is missing")
    bs = point(data["bs"], "bs")
    num_uavs = integer(data["num_uavs"], "num_uavs")
    r_u2u = number(data["r_u2u"], "r_u2u")
    r_u2b = number(data["r_u2b"], "r_u2b")
    if not isinstance(data["cps"], list):
        raise InputError("cps", data["cps"], "expected a list of CPs")
    cps = []
    for k, raw in enumerate(data["cps"]):
        raw = mapping(raw, f"cps[{k}]")
        for key in raw:
            if key not in ("xy", "hover", "uav"):
                raise InputError(f"cps[{k}].{key}", raw[key], "unknown CP field; known: xy, hover, uav")
        if "xy" not in raw or "hover" not in raw:
            raise InputError(f"cps[{k}]", dict(raw), "a CP needs xy and hover")
        xy = point(raw["xy"], f"cps[{k}].xy")
        hover = number(raw["hover"], f"cps[{k}].hover")
        if "uav" in raw and raw["uav"] is not None:
            uav = integer(raw["uav"], f"cps[{k}].uav")
        else:
            uav = region_index(float(np.hypot(xy[0] - bs[0], xy[1] - bs[1])), r_u2b, r_u2u)
        cps.append(CP(xy=xy, hover=hover, uav=uav))
    source = data.get("source")
    if source is not None:
        source = dict(mapping(source, "source"))
    name = data.get("name", "unnamed")
    if not isinstance(name, str):
        raise InputError("name", name, "expected a string")
    return Instance(
        name=name,
        bs=bs,
        num_uavs=num_uavs,
        r_u2u=r_u2u,
        r_u2b=r_u2b,
        v_max=number(data["v_max"], "v_max"),
        d_safe=number(data["d_safe"], "d_safe"),
        cps=tuple(cps),
        source=source,
        extra={k: v for k, v in data.items() if k not in _KNOWN},
    )


def load_instance(path: str | Path) -> Instance:
    """Read and validate an instance file."""
    return instance_from_dict(read_json(path))


def save_instance(instance: Instance, path: str | Path) -> None:
    """Write an instance file."""
    write_json(instance.to_dict(), path)
