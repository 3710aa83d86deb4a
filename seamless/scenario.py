"""Scenario parameters and sensor-level scenarios (docs/model.md section 1).

A *scenario* is the sensor-level input: the region, the sensor nodes (SNs)
with their positions and data sizes, and the channel and UAV parameters of
the paper. Clustering (:mod:`seamless.clustering`) turns it into collection
points; the channel model (:mod:`seamless.channel`) gives the radii.

A scenario file is one flat JSON object: the parameter names of
:class:`ScenarioParams` (each optional, the paper's value by default), the
SNs as ``"sns": [{"xy": [x, y], "bits": 1e7}, ...]`` and optionally
``"seed"``. An unknown top-level name is an error, so that a typo never falls
back silently to a default.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from seamless.errors import InputError
from seamless.jsonio import at_most, integer, kind_of, mapping, number, point, read_json
from seamless.jsonio import seed as _seed_value
from seamless.limits import MAX_DB, MAX_KMEANS_N_INIT, MAX_LENGTH, MAX_SNS
from seamless.outputs import write_output

__all__ = [
    "CLUSTERING_METHODS",
    "PARAM_NAMES",
    "ScenarioParams",
    "Scenario",
    "generate_scenario",
    "scenario_to_dict",
    "scenario_from_dict",
    "params_to_dict",
    "params_from_dict",
    "scenario_text",
    "save_scenario",
    "load_scenario",
    "load_params",
    "seed_from_dict",
]

#: Clustering methods understood by :func:`seamless.clustering.cluster_sns`.
CLUSTERING_METHODS: tuple[str, ...] = ("kmeans", "balanced")

# Field kinds, used by validation and by the JSON reader.
_INT_FIELDS = ("num_sns", "n_th", "kmeans_n_init")
_POINT_FIELDS = ("bs",)
_STR_FIELDS = ("clustering",)
_LENGTH_FIELDS = ("area_x", "area_y", "altitude", "bs_height", "d_safe")
_DB_FIELDS = ("noise_dbm", "gamma_g2u_db", "gamma_u2u_db", "gamma_u2b_db", "beta_0_db")


def _db_to_linear(db: float) -> float:
    return 10.0 ** (db / 10.0)


@dataclass(frozen=True)
class ScenarioParams:
    """Parameters of a scenario; the defaults are the paper's (Section V).

    Attributes
    ----------
    area_x, area_y
        Side lengths ``L_x``, ``L_y`` of the region ``[0, L_x] x [0, L_y]``
        (m). Paper: 8000 x 8000.
    num_sns
        Number ``N`` of SNs (>= 1). Paper: 1000.
    bits
        Data size ``Q_n`` of every generated SN (bit). Paper: 1e7.
    a, b
        Environment parameters ``a``, ``b`` of the LoS probability, eq. (1)
        (dimensionless; ``b`` per degree). Both > 0. Paper: 4.88, 0.43.
    kappa
        Additional NLoS attenuation factor ``kappa`` of eq. (2), in (0, 1].
        Paper: 0.2.
    alpha
        Path-loss exponent ``alpha`` of eq. (2), > 0. Paper: 2.
    altitude
        Flight altitude ``H`` of every UAV (m). Paper: 100.
    bs_height
        Antenna height ``H_B`` of the BS (m), ``0 <= H_B < H``. Paper: 20.
    v_max
        Maximum UAV speed ``V_max`` (m/s). Paper: 30.
    d_safe
        Minimum separation ``D_s`` between UAVs (m), >= 0. Paper: 30.
    n_th
        Service capacity ``N_th``: most SNs one UAV serves at once (>= 1).
        Paper: 60.
    bandwidth
        Total bandwidth ``B`` of the SN-UAV link (Hz). Paper: 2e6.
    p_u
        UAV transmit power ``P_u`` (W). Paper: 0.1.
    p_s
        SN transmit power ``P_s`` (W). Paper: 0.05.
    noise_dbm
        Noise power ``sigma^2`` (dBm). Paper: -110.
    gamma_g2u_db, gamma_u2u_db, gamma_u2b_db
        SNR thresholds ``gamma_G2U^th``, ``gamma_U2U^th``, ``gamma_U2B^th``
        (dB). Paper: 20, 19.5, 13.
    beta_0_db
        Channel gain ``beta_0`` at the 1 m reference distance (dB). Not given
        in the paper; -40 dB is this project's stated assumption (docs/model.md
        section 1).
    bs
        Horizontal BS position ``q_0`` (m). Paper: the lower-left corner.
    clustering
        SN clustering method: ``"kmeans"`` (Algorithm 1 literally) or
        ``"balanced"`` (size-constrained K-means, see
        :mod:`seamless.clustering`).
    kmeans_n_init
        Restarts of k-means++ for every ``K`` (the least-inertia one is kept).
        Not in the paper; scikit-learn's own default is 1.

    Raises
    ------
    InputError
        On a value of the wrong type or outside its domain; the message names
        the field and the value.
    """

    area_x: float = 8000.0
    area_y: float = 8000.0
    num_sns: int = 1000
    bits: float = 1e7
    a: float = 4.88
    b: float = 0.43
    kappa: float = 0.2
    alpha: float = 2.0
    altitude: float = 100.0
    bs_height: float = 20.0
    v_max: float = 30.0
    d_safe: float = 30.0
    n_th: int = 60
    bandwidth: float = 2e6
    p_u: float = 0.1
    p_s: float = 0.05
    noise_dbm: float = -110.0
    gamma_g2u_db: float = 20.0
    gamma_u2u_db: float = 19.5
    gamma_u2b_db: float = 13.0
    beta_0_db: float = -40.0
    bs: tuple[float, float] = (0.0, 0.0)
    clustering: str = "kmeans"
    kmeans_n_init: int = 10

    def __post_init__(self) -> None:
        # Types first (normalising ints, floats and the BS point), then ranges.
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in _INT_FIELDS:
                normal: Any = integer(value, f.name)
            elif f.name in _POINT_FIELDS:
                normal = point(value, f.name)
            elif f.name in _STR_FIELDS:
                if not isinstance(value, str):
                    raise InputError(f.name, value, "expected a string")
                normal = value
            else:
                normal = number(value, f.name)
            object.__setattr__(self, f.name, normal)

        # Sizes far beyond any supported (seamless.limits), before anything overflows.
        for name in _LENGTH_FIELDS:
            at_most(getattr(self, name), MAX_LENGTH, name, "m")
        for i in (0, 1):
            at_most(self.bs[i], MAX_LENGTH, f"bs[{i}]", "m")
        for name in _DB_FIELDS:
            at_most(getattr(self, name), MAX_DB, name, "dB")
        if self.num_sns > MAX_SNS:
            raise InputError("num_sns", self.num_sns, f"more than the supported {MAX_SNS} SNs")
        if self.kmeans_n_init > MAX_KMEANS_N_INIT:
            raise InputError("kmeans_n_init", self.kmeans_n_init,
                             f"more than the supported {MAX_KMEANS_N_INIT} restarts")

        positive = ("area_x", "area_y", "bits", "altitude", "v_max", "bandwidth", "p_u", "p_s")
        for name in positive:
            if getattr(self, name) <= 0:
                raise InputError(name, getattr(self, name), "must be > 0")
        for name in ("num_sns", "n_th", "kmeans_n_init"):
            if getattr(self, name) < 1:
                raise InputError(name, getattr(self, name), "must be >= 1")
        for name, why in (("a", "the LoS probability"), ("b", "the LoS probability"),
                          ("alpha", "the path loss")):
            if getattr(self, name) <= 0:
                raise InputError(name, getattr(self, name),
                                 f"must be > 0 for {why} to fall with distance")
        if not 0.0 < self.kappa <= 1.0:
            raise InputError("kappa", self.kappa, "must lie in (0, 1]")
        if self.d_safe < 0:
            raise InputError("d_safe", self.d_safe, "must be >= 0")
        if self.bs_height < 0:
            raise InputError("bs_height", self.bs_height, "must be >= 0")
        if self.bs_height >= self.altitude:
            raise InputError(
                "bs_height", self.bs_height,
                f"must be below the UAV altitude {self.altitude} (the U2B model needs H - H_B > 0)",
            )
        if self.clustering not in CLUSTERING_METHODS:
            raise InputError("clustering", self.clustering,
                             f"unknown clustering method; known: {', '.join(CLUSTERING_METHODS)}")

    @property
    def beta_0(self) -> float:
        """Reference channel gain ``beta_0``, linear."""
        return _db_to_linear(self.beta_0_db)

    @property
    def noise_w(self) -> float:
        """Noise power ``sigma^2`` in watts."""
        return _db_to_linear(self.noise_dbm - 30.0)

    @property
    def gamma_g2u(self) -> float:
        """SN-UAV SNR threshold, linear."""
        return _db_to_linear(self.gamma_g2u_db)

    @property
    def gamma_u2u(self) -> float:
        """UAV-UAV SNR threshold, linear."""
        return _db_to_linear(self.gamma_u2u_db)

    @property
    def gamma_u2b(self) -> float:
        """UAV-BS SNR threshold, linear."""
        return _db_to_linear(self.gamma_u2b_db)


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(ScenarioParams))


@dataclass(frozen=True, eq=False)
class Scenario:
    """A sensor-level scenario.

    Attributes
    ----------
    params
        The parameters; ``params.num_sns`` equals the number of SNs.
    sns_xy
        SN positions ``w_n``, shape ``(N, 2)`` (m), inside
        ``[0, area_x] x [0, area_y]``. Read-only.
    sns_bits
        SN data sizes ``Q_n``, shape ``(N,)`` (bit), all > 0. Read-only.
    seed
        Seed the scenario was generated with, or ``None``.

    Raises
    ------
    InputError
        On an SN outside the region (field ``sns[i].xy``), a non-positive
        data size (``sns[i].bits``), no SNs, or mismatched shapes.
    """

    params: ScenarioParams
    sns_xy: np.ndarray
    sns_bits: np.ndarray
    seed: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.params, ScenarioParams):
            raise InputError("params", self.params, "expected a ScenarioParams")
        xy = np.array(self.sns_xy, dtype=float, copy=True)
        bits = np.array(self.sns_bits, dtype=float, copy=True)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise InputError("sns_xy", xy.shape, "expected shape (N, 2)")
        if len(xy) < 1:
            raise InputError("sns", [], "a scenario needs at least one SN")
        if bits.shape != (len(xy),):
            raise InputError("sns_bits", bits.shape, f"expected shape ({len(xy)},)")
        p = self.params
        bad = np.flatnonzero(~np.isfinite(xy).all(axis=1))
        if bad.size:
            i = int(bad[0])
            raise InputError(f"sns[{i}].xy", xy[i].tolist(), "expected finite coordinates")
        inside = (xy[:, 0] >= 0) & (xy[:, 0] <= p.area_x) & (xy[:, 1] >= 0) & (xy[:, 1] <= p.area_y)
        bad = np.flatnonzero(~inside)
        if bad.size:
            i = int(bad[0])
            raise InputError(f"sns[{i}].xy", xy[i].tolist(),
                             f"outside the region [0, {p.area_x}] x [0, {p.area_y}]")
        bad = np.flatnonzero(~(np.isfinite(bits) & (bits > 0)))
        if bad.size:
            i = int(bad[0])
            raise InputError(f"sns[{i}].bits", float(bits[i]), "must be a finite number > 0")
        if p.num_sns != len(xy):
            raise InputError("num_sns", p.num_sns, f"does not match the {len(xy)} SNs given")
        if self.seed is not None:
            object.__setattr__(self, "seed", _seed_value(self.seed))
        xy.setflags(write=False)
        bits.setflags(write=False)
        object.__setattr__(self, "sns_xy", xy)
        object.__setattr__(self, "sns_bits", bits)

    @property
    def num_sns(self) -> int:
        """Number ``N`` of SNs."""
        return len(self.sns_xy)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return (
            self.params == other.params
            and self.seed == other.seed
            and np.array_equal(self.sns_xy, other.sns_xy)
            and np.array_equal(self.sns_bits, other.sns_bits)
        )

    __hash__ = None  # type: ignore[assignment]


def generate_scenario(params: ScenarioParams | None = None, seed: int | None = None) -> Scenario:
    """Draw ``params.num_sns`` SNs uniformly in the region.

    Parameters
    ----------
    params
        Scenario parameters (default: the paper's).
    seed
        Seed of ``numpy.random.default_rng``; ``None`` draws a fresh one.
        The same seed always gives the same SNs.

    Returns
    -------
    Scenario
        Every SN holds ``params.bits`` bits.
    """
    params = ScenarioParams() if params is None else params
    seed = None if seed is None else _seed_value(seed)
    rng = np.random.default_rng(seed)
    n = params.num_sns
    xy = np.column_stack([rng.uniform(0.0, params.area_x, n), rng.uniform(0.0, params.area_y, n)])
    return Scenario(params, xy, np.full(n, params.bits), seed)


# --------------------------------------------------------------------- JSON


def params_to_dict(params: ScenarioParams) -> dict[str, Any]:
    """Parameters as a JSON-ready dict (field names as keys)."""
    d = dataclasses.asdict(params)
    d["bs"] = list(params.bs)
    return d


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """A scenario as the flat JSON object of a scenario file."""
    d = params_to_dict(scenario.params)
    d["seed"] = scenario.seed
    d["sns"] = [
        {"xy": [float(x), float(y)], "bits": float(q)}
        for (x, y), q in zip(scenario.sns_xy, scenario.sns_bits)
    ]
    return d


def _check_names(data: Mapping[str, Any], where: str) -> None:
    kind = kind_of(data)
    if kind not in (None, "a scenario file"):
        raise InputError("scenario", where, f"looks like {kind}, not a scenario or its parameters")
    known = PARAM_NAMES + ("sns", "seed")
    for name in data:
        if name not in known:
            raise InputError(str(name), data[name],
                             f"unknown scenario field; known: {', '.join(known)}")


def _parse_params(data: Mapping[str, Any]) -> dict[str, Any]:
    """Type-check the parameter names present in ``data``; returns kwargs."""
    kwargs: dict[str, Any] = {}
    for name in PARAM_NAMES:
        if name not in data:
            continue
        value = data[name]
        if name in _INT_FIELDS:
            kwargs[name] = integer(value, name)
        elif name in _POINT_FIELDS:
            kwargs[name] = point(value, name)
        elif name in _STR_FIELDS:
            if not isinstance(value, str):
                raise InputError(name, value, "expected a string")
            kwargs[name] = value
        else:
            kwargs[name] = number(value, name)
    return kwargs


def _parse_sns(value: Any) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(value, list):
        raise InputError("sns", value, "expected a list of {\"xy\": [x, y], \"bits\": Q}")
    if not value:
        raise InputError("sns", value, "a scenario needs at least one SN")
    if len(value) > MAX_SNS:
        raise InputError("sns", f"<{len(value)} SNs>", f"more than the supported {MAX_SNS} SNs")
    xy = np.empty((len(value), 2))
    bits = np.empty(len(value))
    for i, entry in enumerate(value):
        entry = mapping(entry, f"sns[{i}]")
        for key in entry:
            if key not in ("xy", "bits"):
                raise InputError(f"sns[{i}].{key}", entry[key], "unknown SN field; known: xy, bits")
        for key in ("xy", "bits"):
            if key not in entry:
                raise InputError(f"sns[{i}].{key}", None, "missing")
        xy[i] = point(entry["xy"], f"sns[{i}].xy")
        bits[i] = number(entry["bits"], f"sns[{i}].bits")
    return xy, bits


def _params_with_sns(data: Mapping[str, Any], num_given: int | None) -> ScenarioParams:
    kwargs = _parse_params(data)
    if num_given is not None:
        if "num_sns" in kwargs and kwargs["num_sns"] != num_given:
            raise InputError("num_sns", kwargs["num_sns"],
                             f"does not match the {num_given} SNs listed in sns")
        kwargs["num_sns"] = num_given
    return ScenarioParams(**kwargs)


def seed_from_dict(data: Mapping[str, Any]) -> int | None:
    """The ``"seed"`` of a scenario or config file: a non-negative integer, or ``None``
    when absent or ``null``."""
    value = data.get("seed")
    return None if value is None else _seed_value(value)


def params_from_dict(data: Mapping[str, Any], where: str = "the scenario") -> ScenarioParams:
    """Parameters from a flat dict; unknown names are an error.

    ``"sns"`` and ``"seed"`` are checked and not returned; when ``"sns"`` is
    present ``num_sns`` is taken from its length (a ``num_sns`` in the dict
    must then agree). ``where`` names the file in errors about the whole of it.
    """
    data = mapping(data, "scenario")
    _check_names(data, where)
    seed_from_dict(data)
    num_given = None
    if "sns" in data:
        num_given = len(_parse_sns(data["sns"])[0])
    return _params_with_sns(data, num_given)


def scenario_from_dict(data: Mapping[str, Any], where: str = "the scenario") -> Scenario:
    """A scenario from the flat JSON object of a scenario file.

    Missing parameters take the paper's values; ``"sns"`` is required;
    ``num_sns`` must equal ``len(sns)`` or be absent (it is then set from
    ``len(sns)``). ``"seed"`` is an integer or ``null``.

    Raises
    ------
    InputError
        On an unknown name, a wrong type or an out-of-domain value.
    """
    data = mapping(data, "scenario")
    _check_names(data, where)
    if "sns" not in data:
        raise InputError("sns", None,
                         f"missing in {where}: a scenario lists its SNs (use load_params for parameters only)")
    xy, bits = _parse_sns(data["sns"])
    params = _params_with_sns(data, len(xy))
    return Scenario(params, xy, bits, seed_from_dict(data))


def scenario_text(scenario: Scenario) -> str:
    """The text of a scenario file (parameters first, one SN a line).

    Floats are written with ``repr`` precision, so that the file reads back
    as ``scenario``.
    """
    d = scenario_to_dict(scenario)
    sns = d.pop("sns")
    head = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in d.items())
    body = ",\n".join(f"    {json.dumps(s)}" for s in sns)
    return "{\n" + head + ',\n  "sns": [\n' + body + "\n  ]\n}\n"


def save_scenario(scenario: Scenario, path: str | Path, flag: str | None = None) -> None:
    """Write a scenario file (:func:`scenario_text`), atomically; ``load_scenario(path) == scenario``."""
    write_output(path, scenario_text(scenario), flag)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file written by :func:`save_scenario` or by hand.

    Raises
    ------
    InputError
        On an unreadable or malformed file (naming the file and the position
        of the JSON error) and on any invalid content.
    """
    return scenario_from_dict(mapping(read_json(path), str(path)), where=str(path))


def load_params(path: str | Path) -> ScenarioParams:
    """Read a parameter (config) file: the parameters of a scenario file.

    The file may also be a full scenario file: then its SNs are checked, not
    returned, and ``num_sns`` is set from their number; ``"seed"`` is
    checked, not returned (:func:`seed_from_dict`). Use :func:`load_scenario`
    to keep the SNs.
    """
    return params_from_dict(mapping(read_json(path), str(path)), where=str(path))
