"""Benchmark configs: the file format of ``seamless bench`` and its validation.

A config is a TOML (or YAML) file::

    name = "default"                 # names the output folder, results/bench/NAME
    description = "..."
    time_limit = 60                  # seconds per task, unless a method sets its own
    repetitions = 1                  # runs of every (instance, method) pair

    [[instances]]                    # a family of CP instances
    family = "generated"
    generator = "generate"           # seamless.generate.generate_instance
    K = [3, 4]                       # every K x M x seed
    M = [1, 2]
    seeds = [0, 1]

    [[instances]]
    family = "scenario-3km"
    generator = "scenario"           # scenario -> Algorithm 1 -> CP instance
    params = { area_x = 3000.0, area_y = 3000.0, num_sns = 60 }
    sweep = { num_sns = [60, 120] }  # optional: one swept scenario parameter
    seeds = [0, 1, 2]

    [[instances]]
    family = "mine"
    files = ["path/to/instance.json"]   # relative to the config's folder

    [[methods]]
    method = "pmtp"                  # any method of seamless.method (seamless plan/solve/bound --help)
    [[methods]]
    method = "stage-milp"
    label = "milp-multi"             # the name in reports (default: the method)
    options = { flow = "multi" }     # the method's options (its options dataclass), checked
    time_limit = 30
    max_K = 8                        # optional filters on the instance
    min_K = 1
    families = ["generated"]         # optional: only these [[instances]] families (default: all)

    [report]                         # optional, see ReportSpec
    reference = "milp-multi"
    shift = 10.0
    target = 0.01

Every field is checked when the file is read; a bad one raises
:class:`seamless.errors.InputError` naming it (``methods[2].time_limit``)
with its value, before any task runs.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from seamless.errors import InputError, UnreadableInput

__all__ = ["BenchConfig", "InstanceFamily", "MethodSpec", "ReportSpec", "load_config", "config_from_dict"]

GENERATORS = ("generate", "scenario")
GENERATE_KEYS = ("r_u2u", "r_u2b", "v_max", "d_safe", "hover", "fill")


@dataclass(frozen=True)
class InstanceFamily:
    """One ``[[instances]]`` table.

    Attributes
    ----------
    family
        Its name in the results.
    generator
        ``"generate"``, ``"scenario"`` or ``"file"``.
    K, M
        For ``generate``: the values of ``K`` and ``M`` (every pair).
    seeds
        Seeds of the generator (not used for files).
    params
        For ``generate``: extra keyword arguments of ``generate_instance``; for
        ``scenario``: scenario parameters (``seamless.scenario``), on top of the
        paper's.
    sweep
        For ``scenario``: ``(name, values)`` of one swept parameter, or ``None``.
    files
        For ``file``: instance files (absolute paths).
    """

    family: str
    generator: str
    K: tuple[int, ...] = ()
    M: tuple[int, ...] = ()
    seeds: tuple[int, ...] = (0,)
    params: Mapping[str, Any] = field(default_factory=dict)
    sweep: tuple[str, tuple[Any, ...]] | None = None
    files: tuple[str, ...] = ()


@dataclass(frozen=True)
class MethodSpec:
    """One ``[[methods]]`` table: a solver, its options and its time limit.

    ``min_K``/``max_K`` and ``families`` (names of ``[[instances]]`` tables;
    ``None``: every family) choose the instances it runs on.
    """

    method: str
    label: str
    options: Mapping[str, Any]
    time_limit: float
    min_K: int = 0
    max_K: int | None = None
    families: tuple[str, ...] | None = None

    def applies_to(self, num_cps: int) -> bool:
        return num_cps >= self.min_K and (self.max_K is None or num_cps <= self.max_K)

    def applies_to_family(self, family: str) -> bool:
        return self.families is None or family in self.families


@dataclass(frozen=True)
class ReportSpec:
    """The ``[report]`` table: how ``benchmarks.report`` reads the results.

    Attributes
    ----------
    reference
        Label of the exact method whose certified interval the gap tables
        measure everything against (``None``: no gap table).
    shift
        Shift (s) of the shifted geometric means of times.
    target
        Time to target: the time to a plan within ``target`` (relative) of the
        best plan any method found on the instance.
    """

    reference: str | None = None
    shift: float = 10.0
    target: float = 0.01


@dataclass(frozen=True)
class BenchConfig:
    """A whole config file, checked."""

    name: str
    description: str
    time_limit: float
    repetitions: int
    instances: tuple[InstanceFamily, ...]
    methods: tuple[MethodSpec, ...]
    report: ReportSpec = ReportSpec()
    path: str | None = None


# -- field checks ---------------------------------------------------------------------------
def _table(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InputError(where, value, "expected a table")
    return value


def _known(table: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in allowed:
            raise InputError(f"{where}.{key}" if where else key, table[key],
                             f"unknown field; known: {', '.join(allowed)}")


def _str(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise InputError(where, value, "expected a non-empty string")
    return value


def _int_list(value: Any, where: str, low: int) -> tuple[int, ...]:
    values = value if isinstance(value, list) else [value]
    if not values:
        raise InputError(where, value, "expected at least one value")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise InputError(where, value, f"expected integers >= {low}")
    return tuple(values)


def _time_limit(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise InputError(where, value, "expected a positive number of seconds")
    return float(value)


def _family(raw: Any, where: str, base: Path) -> InstanceFamily:
    t = _table(raw, where)
    name = _str(t.get("family"), f"{where}.family")
    if "files" in t:
        _known(t, ("family", "files"), where)
        files = t["files"] if isinstance(t["files"], list) else [t["files"]]
        if not files:
            raise InputError(f"{where}.files", t["files"], "expected at least one file")
        paths = []
        for f in files:
            p = Path(_str(f, f"{where}.files"))
            p = p if p.is_absolute() else (base / p)
            if not p.is_file():
                raise InputError(f"{where}.files", str(f), "no such file")
            paths.append(str(p.resolve()))
        return InstanceFamily(name, "file", files=tuple(paths))
    gen = t.get("generator")
    if gen not in GENERATORS:
        raise InputError(f"{where}.generator", gen, f"expected one of {', '.join(GENERATORS)} (or give files)")
    seeds = _int_list(t.get("seeds", [0]), f"{where}.seeds", 0)
    params = dict(_table(t.get("params", {}), f"{where}.params"))
    if gen == "generate":
        _known(t, ("family", "generator", "K", "M", "seeds", "params"), where)
        if "K" not in t or "M" not in t:
            raise InputError(where, dict(t), "the generator 'generate' needs K and M")
        _known(params, GENERATE_KEYS, f"{where}.params")
        from seamless.generate import generate_instance

        try:  # the generator checks its own arguments
            generate_instance(1, 1, 0, **params)
        except InputError as exc:
            raise InputError(f"{where}.params.{exc.field}", exc.value, exc.reason) from None
        except TypeError as exc:
            raise InputError(f"{where}.params", params, str(exc)) from None
        return InstanceFamily(name, gen, K=_int_list(t["K"], f"{where}.K", 0), M=_int_list(t["M"], f"{where}.M", 1),
                              seeds=seeds, params=params)
    _known(t, ("family", "generator", "seeds", "params", "sweep"), where)
    from seamless.scenario import params_from_dict

    sweep = None
    if "sweep" in t:
        sw = _table(t["sweep"], f"{where}.sweep")
        if len(sw) != 1:
            raise InputError(f"{where}.sweep", dict(sw), "expected exactly one swept parameter")
        (pname, values), = sw.items()
        values = values if isinstance(values, list) else [values]
        if not values:
            raise InputError(f"{where}.sweep.{pname}", values, "expected at least one value")
        for v in values:
            _scenario_params(params | {pname: v}, f"{where}.sweep.{pname}", params_from_dict)
        sweep = (pname, tuple(values))
    _scenario_params(params, f"{where}.params", params_from_dict)
    return InstanceFamily(name, gen, seeds=seeds, params=params, sweep=sweep)


def _scenario_params(params: Mapping[str, Any], where: str, check) -> None:
    try:
        check(params)
    except InputError as exc:
        raise InputError(f"{where}.{exc.field}" if not where.endswith(exc.field) else where,
                         exc.value, exc.reason) from None


def _method(raw: Any, where: str, default_limit: float) -> MethodSpec:
    from seamless.method import get_method

    t = _table(raw, where)
    _known(t, ("method", "label", "options", "time_limit", "min_K", "max_K", "families"), where)
    name = t.get("method")
    try:
        found = get_method(name)
    except InputError as exc:
        raise InputError(f"{where}.method", name, exc.reason) from None
    options = dict(_table(t.get("options", {}), f"{where}.options"))
    found.options_type.from_mapping(options, f"{where}.options", bench=True)  # every option checked here
    limit = _time_limit(t["time_limit"], f"{where}.time_limit") if "time_limit" in t else default_limit
    min_k = _int_list(t.get("min_K", 0), f"{where}.min_K", 0)[0]
    max_k = _int_list(t["max_K"], f"{where}.max_K", 0)[0] if "max_K" in t else None
    label = _str(t.get("label", name), f"{where}.label")
    families = None
    if "families" in t:
        raw = t["families"] if isinstance(t["families"], list) else [t["families"]]
        if not raw:
            raise InputError(f"{where}.families", t["families"], "expected at least one family name")
        families = tuple(_str(f, f"{where}.families") for f in raw)
    return MethodSpec(name, label, options, limit, min_k, max_k, families)


def config_from_dict(data: Mapping[str, Any], base: Path = Path("."), path: str | None = None) -> BenchConfig:
    """Check a parsed config and build it. ``base`` resolves relative instance files."""
    t = _table(data, "config")
    _known(t, ("name", "description", "time_limit", "repetitions", "instances", "methods", "report"), "")
    name = _str(t.get("name"), "name")
    limit = _time_limit(t.get("time_limit", 60), "time_limit")
    reps = _int_list(t.get("repetitions", 1), "repetitions", 1)[0]
    fams, meths = t.get("instances"), t.get("methods")
    if not isinstance(fams, list) or not fams:
        raise InputError("instances", fams, "expected at least one [[instances]] table")
    if not isinstance(meths, list) or not meths:
        raise InputError("methods", meths, "expected at least one [[methods]] table")
    families = tuple(_family(f, f"instances[{i}]", base) for i, f in enumerate(fams))
    methods = tuple(_method(m, f"methods[{i}]", limit) for i, m in enumerate(meths))
    names = [f.family for f in families]
    seen: dict[str, MethodSpec] = {}
    for i, m in enumerate(methods):
        for f in m.families or ():
            if f not in names:
                raise InputError(f"methods[{i}].families", f, f"no [[instances]] family has this name; "
                                                               f"families: {', '.join(dict.fromkeys(names))}")
        # one label may be split over K ranges or families (e.g. a longer limit for larger K), never overlap
        for other in [o for o in methods[:i] if o.label == m.label]:
            lo, hi = max(m.min_K, other.min_K), min(m.max_K or 10**9, other.max_K or 10**9)
            shared = (m.families is None or other.families is None or set(m.families) & set(other.families))
            if lo <= hi and shared:
                raise InputError(f"methods[{i}].label", m.label,
                                 "another method with this label covers the same K and families")
        seen[m.label] = m
    rep = _table(t.get("report", {}), "report")
    _known(rep, ("reference", "shift", "target"), "report")
    reference = rep.get("reference")
    if reference is not None and reference not in seen:
        raise InputError("report.reference", reference, f"no method has this label; labels: {', '.join(seen)}")
    shift = rep.get("shift", 10.0)
    if isinstance(shift, bool) or not isinstance(shift, (int, float)) or shift < 0:
        raise InputError("report.shift", shift, "expected a non-negative number of seconds")
    target = rep.get("target", 0.01)
    if isinstance(target, bool) or not isinstance(target, (int, float)) or not 0 <= target < 1:
        raise InputError("report.target", target, "expected a relative tolerance in [0, 1)")
    report = ReportSpec(reference, float(shift), float(target))
    return BenchConfig(name, str(t.get("description", "")), limit, reps, families, methods, report, path)


def load_config(path: str | Path) -> BenchConfig:
    """Read and check a config file (``.toml``, or ``.yaml``/``.yml``)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise UnreadableInput("config", str(p), str(exc)) from None
    try:
        if p.suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:
        kind = "YAML" if p.suffix in (".yaml", ".yml") else "TOML"
        raise UnreadableInput("config", str(p), f"not valid {kind}: {exc}") from None
    return config_from_dict(data, p.parent, str(p))

