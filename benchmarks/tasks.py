"""Tasks of a benchmark run: one (instance, method, options, repetition) each, with a stable key.

The key is a hash of what the measurement depends on: the instance's recipe
(generator, its parameters and seed, or the file's SHA-256), the method, the
options as the config writes them, the time limit and the repetition. Labels,
family names and the order of the config do not enter it, so a reordered or
extended config keeps every finished task.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from benchmarks.config import BenchConfig, InstanceFamily
from seamless.errors import InputError
from seamless.instance import Instance

__all__ = ["Task", "expand", "make_instance", "task_key"]


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def task_key(recipe: Mapping[str, Any], method: str, options: Mapping[str, Any], time_limit: float,
             repetition: int) -> str:
    """The stable key of one task (16 hex digits of SHA-256)."""
    blob = _canonical({"instance": recipe, "method": method, "options": dict(options),
                       "time_limit": float(time_limit), "repetition": int(repetition)})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Task:
    """One measurement; plain data, so that it travels to any Dask worker."""

    key: str
    config: str
    family: str
    recipe: Mapping[str, Any]
    method: str
    label: str
    options: Mapping[str, Any]
    time_limit: float
    repetition: int
    sweep_param: str | None = None
    sweep_value: Any = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _sha256(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def recipes(fam: InstanceFamily) -> list[tuple[dict[str, Any], str | None, Any]]:
    """The instance recipes of a family, each with its sweep parameter and value."""
    if fam.generator == "file":
        return [({"generator": "file", "sha256": _sha256(f), "path": f}, None, None) for f in fam.files]
    if fam.generator == "generate":
        return [({"generator": "generate", "K": k, "M": m, "seed": s, "params": dict(fam.params)}, None, None)
                for k in fam.K for m in fam.M for s in fam.seeds]
    out = []
    points = [(None, None)] if fam.sweep is None else [(fam.sweep[0], v) for v in fam.sweep[1]]
    for pname, value in points:
        params = dict(fam.params) if pname is None else dict(fam.params) | {pname: value}
        out += [({"generator": "scenario", "params": params, "seed": s}, pname, value) for s in fam.seeds]
    return out


def _key_recipe(recipe: Mapping[str, Any]) -> dict[str, Any]:
    """What of a recipe enters the key: a file by its content, not its path."""
    return {k: v for k, v in recipe.items() if k != "path"}


def instance_name(recipe: Mapping[str, Any], family: str, sweep_param: str | None = None) -> str:
    """``gen-k5-m2-s0``, a file's stem, or ``FAMILY[-PARAMVALUE]-sSEED`` for scenarios."""
    if recipe["generator"] == "generate":
        return f"gen-k{recipe['K']}-m{recipe['M']}-s{recipe['seed']}"
    if recipe["generator"] == "file":
        return Path(recipe["path"]).stem
    if sweep_param is None:
        tag = ""
    else:
        v = recipe["params"][sweep_param]
        tag = f"-{sweep_param}{v:g}" if isinstance(v, (int, float)) else f"-{sweep_param}-{v}"
    return f"{family}{tag}-s{recipe['seed']}"


def make_instance(recipe: Mapping[str, Any], name: str | None = None) -> Instance:
    """Build the CP instance a recipe describes (deterministic)."""
    return _make(_canonical(dict(recipe)), name)


@lru_cache(maxsize=256)
def _make(recipe_json: str, name: str | None) -> Instance:
    recipe = json.loads(recipe_json)
    gen = recipe["generator"]
    if gen == "generate":
        from seamless.generate import generate_instance

        params = dict(recipe.get("params", {}))
        if "hover" in params:
            params["hover"] = tuple(params["hover"])
        return generate_instance(recipe["K"], recipe["M"], recipe["seed"], name=name, **params)
    if gen == "scenario":
        from seamless.build import build_instance
        from seamless.scenario import generate_scenario, params_from_dict

        sc = generate_scenario(params_from_dict(recipe["params"]), recipe["seed"])
        built = build_instance(sc, name=name)
        cl = built.clustering  # what Algorithm 1 did, for the rows' instance_facts (the methods never read it)
        stats = {"k_initial": cl.k_initial, "k_rounds": cl.num_rounds, "n_max": cl.n_max,
                 "n_min": int(cl.sizes.min()), "d_max": cl.d_max}
        return dataclasses.replace(built.instance, source={**built.instance.source, "cluster_stats": stats})
    if gen == "file":
        from seamless.instance import load_instance

        if _sha256(recipe["path"]) != recipe["sha256"]:
            raise InputError("instances.files", recipe["path"], "the file changed since the run was planned")
        return load_instance(recipe["path"])
    raise InputError("recipe.generator", gen, "unknown generator")


def _num_cps(recipe: Mapping[str, Any]) -> int:
    if recipe["generator"] == "generate":
        return int(recipe["K"])
    return make_instance(recipe).num_cps


def expand(config: BenchConfig) -> list[Task]:
    """Every task of a config, in config order (families, then methods, then repetitions).

    Methods with ``families`` only get those families' instances; with
    ``min_K``/``max_K`` only the instances in range (for scenario and file
    instances this builds the instance to count its CPs).

    Raises
    ------
    InputError
        If two methods of the config would run the same task.
    """
    tasks: list[Task] = []
    seen: dict[str, str] = {}
    for fam in config.instances:
        for recipe, pname, value in recipes(fam):
            name = instance_name(recipe, fam.family, pname)
            k = None
            for i, m in enumerate(config.methods):
                if not m.applies_to_family(fam.family):
                    continue
                if m.min_K > 0 or m.max_K is not None:
                    k = _num_cps(recipe) if k is None else k
                    if not m.applies_to(k):
                        continue
                for rep in range(config.repetitions):
                    key = task_key(_key_recipe(recipe), m.method, m.options, m.time_limit, rep)
                    if key in seen:
                        if seen[key] == f"{name}/{m.label}":
                            continue  # the same instance listed twice
                        raise InputError(f"methods[{i}]", m.label,
                                         f"runs the same task as {seen[key]} (same method, options and limit)")
                    seen[key] = f"{name}/{m.label}"
                    tasks.append(Task(key, config.name, fam.family, {**recipe, "name": name}, m.method, m.label,
                                      dict(m.options), m.time_limit, rep, pname, value))
    return tasks
