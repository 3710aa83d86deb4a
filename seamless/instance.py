"""The CP instance: the input of every planner and formulation (docs/model.md section 4).

An instance holds the collection points (CPs) with their hover times and
region owners, the BS, the number of UAVs, the two backhaul ranges, the speed
limit and the safety distance. It is immutable; ``cps[k].uav`` is always set
(computed by the region division when a file leaves it out, or a program
passes ``None``).

Construction validates everything, whichever way the instance comes (a file,
a generator, a scenario): at least one CP, ranges, speeds, coordinates and
counts within the supported sizes of :mod:`seamless.limits`, every CP within
the reach of the region rings (with the verifier's 1e-3 m tolerance).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from seamless.errors import InputError
from seamless.jsonio import at_most, integer, kind_of, mapping, number, point, read_json, write_json
from seamless.limits import DIST_TOL, MAX_CPS, MAX_LENGTH, MAX_SPEED, MAX_TIME, MAX_UAVS, MIN_SPEED
from seamless.regions import reach, region_index

__all__ = ["CP", "Instance", "check_parameters", "load_instance", "save_instance", "instance_from_dict"]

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
        Region owner, 0-based (eq. 18); ``None`` when making an instance means
        "by the region division", and the instance stores the result.
    """

    xy: tuple[float, float]
    hover: float
    uav: int | None = None


@dataclass(frozen=True)
class Instance:
    """A CP instance (docs/model.md section 4).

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
        check_parameters(self.num_uavs, self.r_u2u, self.r_u2b, self.v_max, self.d_safe, self.bs)
        if not self.cps:
            raise InputError("cps", [], "an instance needs at least one CP")
        if len(self.cps) > MAX_CPS:
            raise InputError("cps", f"<{len(self.cps)} CPs>", f"more than the supported {MAX_CPS}")
        outer = reach(self.num_uavs, self.r_u2b, self.r_u2u)
        cps = list(self.cps)
        for k, cp in enumerate(cps):
            for i in (0, 1):
                at_most(cp.xy[i], MAX_LENGTH, f"cps[{k}].xy[{i}]", "m")
            if not 0 <= cp.hover <= MAX_TIME:
                raise InputError(f"cps[{k}].hover", cp.hover, f"expected 0 to {MAX_TIME:g} s")
            d = float(np.hypot(cp.xy[0] - self.bs[0], cp.xy[1] - self.bs[1]))
            if d > outer + DIST_TOL:
                raise InputError(
                    f"cps[{k}].xy",
                    list(cp.xy),
                    f"{d:.3f} m from the BS, beyond the reach {outer:.3f} m of the region "
                    f"rings of {self.num_uavs} UAVs (r_u2b + (num_uavs - 1) r_u2u)",
                )
            if cp.uav is None:
                cps[k] = cp = CP(cp.xy, cp.hover, region_index(d, self.r_u2b, self.r_u2u))
            if not 0 <= cp.uav < self.num_uavs:
                raise InputError(
                    f"cps[{k}].uav", cp.uav, f"no such UAV; UAVs are 0..{self.num_uavs - 1}"
                )
        object.__setattr__(self, "cps", tuple(cps))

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
        """The JSON form of docs/model.md section 4."""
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


def check_parameters(num_uavs: int, r_u2u: float, r_u2b: float, v_max: float, d_safe: float,
                     bs: tuple[float, float] = (0.0, 0.0)) -> None:
    """Check an instance's scalars (the checks of :class:`Instance` before its CPs).

    For generators, to refuse bad arguments before drawing anything.
    """
    if not 1 <= num_uavs <= MAX_UAVS:
        raise InputError("num_uavs", num_uavs,
                         f"expected 1 to {MAX_UAVS} UAVs (the supported sizes, seamless.limits)")
    for name, r in (("r_u2u", r_u2u), ("r_u2b", r_u2b)):
        if not r > 0:
            raise InputError(name, r, "must be positive")
        at_most(r, MAX_LENGTH, name, "m")
    if not MIN_SPEED <= v_max <= MAX_SPEED:
        raise InputError("v_max", v_max, f"expected {MIN_SPEED:g} to {MAX_SPEED:g} m/s")
    if not d_safe >= 0:
        raise InputError("d_safe", d_safe, "must be non-negative")
    at_most(d_safe, MAX_LENGTH, "d_safe", "m")
    for i in (0, 1):
        at_most(bs[i], MAX_LENGTH, f"bs[{i}]", "m")


def instance_from_dict(data: Any, where: str = "the instance") -> Instance:
    """Build and validate an instance from its JSON form.

    A CP without ``uav`` gets its region owner by eq. (18). ``where`` names the
    file (or object) in the errors about the whole of it.
    """
    data = mapping(data, "instance")
    kind = kind_of(data)
    if "cps" not in data and kind is not None:
        raise InputError("instance", where, f"looks like {kind}, not a CP instance (docs/model.md section 4)")
    for key in ("bs", "num_uavs", "r_u2u", "r_u2b", "v_max", "d_safe", "cps"):
        if key not in data:
            raise InputError(key, None, f"required field is missing in {where}")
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
        uav = raw.get("uav")
        cps.append(CP(
            xy=point(raw["xy"], f"cps[{k}].xy"),
            hover=number(raw["hover"], f"cps[{k}].hover"),
            uav=None if uav is None else integer(uav, f"cps[{k}].uav"),
        ))
    source = data.get("source")
    if source is not None:
        source = dict(mapping(source, "source"))
    name = data.get("name", "unnamed")
    if not isinstance(name, str):
        raise InputError("name", name, "expected a string")
    return Instance(
        name=name,
        bs=point(data["bs"], "bs"),
        num_uavs=integer(data["num_uavs"], "num_uavs"),
        r_u2u=number(data["r_u2u"], "r_u2u"),
        r_u2b=number(data["r_u2b"], "r_u2b"),
        v_max=number(data["v_max"], "v_max"),
        d_safe=number(data["d_safe"], "d_safe"),
        cps=tuple(cps),
        source=source,
        extra={k: v for k, v in data.items() if k not in _KNOWN},
    )


def load_instance(path: str | Path) -> Instance:
    """Read and validate an instance file."""
    return instance_from_dict(read_json(path), where=str(path))


def save_instance(instance: Instance, path: str | Path, flag: str | None = None) -> None:
    """Write an instance file (atomically; ``flag`` names the option in errors)."""
    write_json(instance.to_dict(), path, flag)
