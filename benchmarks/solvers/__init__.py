"""Benchmarked methods, one file each, behind :class:`benchmarks.solvers.base.Solver`.

``MODULE_OF`` says which file holds each method, so that a task's process
imports only what its method needs; :func:`solver` loads one method and
:func:`all_solvers` every one (for checking configs).
"""

from __future__ import annotations

import importlib

from benchmarks.solvers.base import Outcome, Progress, Solver
from seamless.errors import InputError

__all__ = ["MODULE_OF", "Outcome", "Progress", "Solver", "all_solvers", "solver"]

MODULE_OF = {
    "pmtp": "heuristic", "ttp": "heuristic", "cstp": "heuristic",
    "bound": "bound",
    "stage-milp": "stage_milp",
    "minlp": "minlp",
    "refine": "refine",
    "time-milp": "time_milp",
}


def _load(module: str) -> dict[str, Solver]:
    try:
        mod = importlib.import_module(f"benchmarks.solvers.{module}")
    except ModuleNotFoundError as exc:
        if exc.name == f"benchmarks.solvers.{module}" or (exc.name or "").startswith("formulations.time_milp"):
            return {}  # that method is not part of this checkout
        raise
    return {s.name: s for s in mod.solvers()}


def solver(name: str) -> Solver:
    """The solver a config's ``method`` names."""
    if name not in MODULE_OF:
        raise InputError("method", name, f"unknown method; known: {', '.join(sorted(MODULE_OF))}")
    found = _load(MODULE_OF[name])
    if name not in found:
        raise InputError("method", name, "this method is not available in this installation")
    return found[name]


def all_solvers() -> dict[str, Solver]:
    """Every available method."""
    out: dict[str, Solver] = {}
    for module in dict.fromkeys(MODULE_OF.values()):
        out.update(_load(module))
    return out
