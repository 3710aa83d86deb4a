"""Benchmarked methods, one file each, behind :class:`benchmarks.solvers.base.Solver`.

``MODULE_OF`` says which file holds each method, so that a task's process
imports only what its method needs; :func:`solver` loads one method.
"""

from __future__ import annotations

import importlib

from benchmarks.solvers.base import Outcome, Progress, Solver
from seamless.errors import InputError

__all__ = ["MODULE_OF", "Outcome", "Progress", "Solver", "solver"]

MODULE_OF = {
    "pmtp": "heuristic", "ttp": "heuristic", "cstp": "heuristic",
    "bound": "bound",
    "stage-milp": "stage_milp",
    "minlp": "minlp",
    "refine": "refine",
    "time-milp": "time_milp",
}


def _load(module: str) -> dict[str, Solver]:
    mod = importlib.import_module(f"benchmarks.solvers.{module}")
    return {s.name: s for s in mod.solvers()}


def solver(name: str) -> Solver:
    """The solver a config's ``method`` names."""
    if name not in MODULE_OF:
        raise InputError("method", name, f"unknown method; known: {', '.join(sorted(MODULE_OF))}")
    return _load(MODULE_OF[name])[name]
