"""The same Pyomo MILP on HiGHS, SCIP or CBC, with its incumbent loaded back into the model.

:func:`solve_model` builds the model into HiGHS through Pyomo's HiGHS
interface (as the project's HiGHS solves always did), solves it there, or lets
SCIP (PySCIPOpt) or CBC (``mip`` with its CBC) read it as the MPS file HiGHS
writes, and puts the incumbent's column values back into the Pyomo variables by
column name. So the project's read-back code (``formulations.solve.stage_plan_from_model``,
``formulations.time_milp.grid_from_model``) reads any solver's solution, and every
solver solves the same rows and columns. Options are the same for every solver and always
set explicitly (their defaults differ: relative gap 1e-4 in HiGHS and CBC, 0 in
SCIP): the relative gap is ``gap`` (0 when ``None``), the absolute gap
:data:`ABS_GAP`, the time limit is wall clock, ``threads`` as given.

The route per solver, and what each can and cannot do, is in the docstring of
its module (:mod:`.highs`, :mod:`.scip`, :mod:`.cbc`); what they share (the
export and its quirks, :class:`MipResult`, the trace) in :mod:`.base`.

>>> res = solve_model(sm.model, "scip", time_limit=60, gap=None, threads=1)   # doctest: +SKIP
>>> res.status, res.objective, res.bound, res.proven_optimal, res.trace[-1]   # doctest: +SKIP
"""

from __future__ import annotations

import importlib
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyomo.environ as pyo

from formulations.mip_solvers.base import (REL_TOL, STATUSES, Export, MipResult, MipSolver, Recorder, TracePoint,
                                           export_model, write_mps)
from seamless.errors import InputError

__all__ = ["SOLVERS", "STATUSES", "ABS_GAP", "MipResult", "TracePoint", "Export", "solve_model", "available",
           "solver_class", "export_model", "write_mps", "max_violation"]

SOLVERS = ("highs", "scip", "cbc")
ABS_GAP = 1e-9  # the absolute gap on every solver (the project's HiGHS solves used 1e-9 with a zero relative gap)
_MODULES = {"highs": ("highs", "HighsSolver"), "scip": ("scip", "ScipSolver"), "cbc": ("cbc", "CbcSolver")}


def solver_class(solver: str) -> type[MipSolver]:
    """The class of a solver name of :data:`SOLVERS`."""
    if solver not in _MODULES:
        raise InputError("solver", solver, f"expected one of {', '.join(SOLVERS)}")
    mod, cls = _MODULES[solver]
    return getattr(importlib.import_module(f"formulations.mip_solvers.{mod}"), cls)


def available(solver: str) -> str | None:
    """``None`` if ``solver`` can run here; else why not, naming the extra that installs it."""
    return solver_class(solver).missing()


def _objective(model: pyo.ConcreteModel):
    objs = list(model.component_data_objects(pyo.Objective, active=True))
    if len(objs) != 1:
        raise InputError("model", model.name, f"needs exactly one active objective, has {len(objs)}")
    return objs[0]


def solve_model(model: pyo.ConcreteModel, solver: str, *, time_limit: float | None, gap: float | None,
                threads: int | None, mip_start: bool = False, progress: Callable[..., None] | None = None,
                mps_path: str | Path | None = None, options: Mapping[str, Any] | None = None) -> MipResult:
    """Solve the Pyomo MILP ``model`` with ``solver`` and load its incumbent into the model's variables.

    ``time_limit`` (s, wall clock, the solver's run only) or ``None``; ``gap``:
    the relative gap, ``None`` for 0 (the project's rule; then a proven optimum
    is ``proven_optimal``); ``threads`` or ``None`` for the solver's default.
    ``mip_start=True`` gives the solver the variables' current values as a
    start (``None`` as 0; what each solver does with it is in its module).
    ``progress(incumbent=..., bound=...)`` is called whenever the trace
    improves; if it raises, the solver is stopped, the incumbent so far is
    loaded, and the exception is re-raised. ``mps_path``: also keep the MPS
    file the solver reads (HiGHS reads none; it is written for it too) there,
    without the objective's constant (:mod:`.base`). ``options`` go to the
    solver as they are (HiGHS and SCIP option names, CBC parameters).

    Nothing is loaded when the solver has no incumbent. Raises
    :class:`seamless.errors.InputError` for a bad option or a solver that is
    not installed (the message names the extra to install).
    """
    cls = solver_class(solver)
    if time_limit is not None and not (isinstance(time_limit, (int, float)) and time_limit > 0):
        raise InputError("time_limit", time_limit, "must be a positive number of seconds")
    if gap is not None and not (isinstance(gap, (int, float)) and 0 <= gap < 1):
        raise InputError("gap", gap, "must be in [0, 1)")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise InputError("threads", threads, "must be a positive integer")
    reason = cls.missing()
    if reason is not None:
        raise InputError("solver", solver, reason)
    obj = _objective(model)
    sense = 1 if obj.sense == pyo.minimize else -1
    rel_gap = 0.0 if gap is None else float(gap)
    opts = {"time_limit": time_limit, "rel_gap": rel_gap, "abs_gap": ABS_GAP, "threads": threads,
            "mip_start": mip_start, "solver_options": dict(options or {})}
    t0 = time.perf_counter()
    start_obj = start_note = None
    if mip_start:
        start_obj = pyo.value(obj.expr, exception=False)
        start_obj = None if start_obj is None else float(start_obj)
    exp = export_model(model)
    s = cls()
    with tempfile.TemporaryDirectory(prefix="seamless-mip-") as tmp:
        path = None
        if cls.reads_file or mps_path is not None:
            path = Path(mps_path) if mps_path is not None else Path(tmp) / "model.mps"
            exp.write(path)
        names = s.load(exp, None if path is None else str(path))
    index = {n: j for j, n in enumerate(exp.names)}
    if len(names) != len(exp.names) or any(n not in index for n in names):
        raise RuntimeError(f"{solver} read columns the export did not write: {[n for n in names if n not in index][:5]}")
    cols = [exp.columns[index[n]] for n in names]
    rows, ncols, nint = s.sizes()
    s.configure(time_limit=time_limit, rel_gap=rel_gap, abs_gap=ABS_GAP, threads=threads, options=opts["solver_options"])
    if mip_start:
        x0 = np.array([float(v.value) if v.value is not None else 0.0 for v in cols])
        integer = np.array([v.is_integer() for v in cols], dtype=bool)
        start_note = s.set_start(x0, integer)
    t1 = time.perf_counter()
    rec = Recorder(sense, progress, offset=exp.offset)
    s.run(rec)
    t2 = time.perf_counter()
    out = s.outcome()
    notes = list(out.notes)
    off = exp.offset
    objective = None if out.objective is None else out.objective + off
    bound = None if out.bound is None else out.bound + off
    confirmed = True
    if out.x is not None:
        for v, val in zip(cols, out.x):
            if not v.fixed:
                v.set_value(float(val), skip_validation=True)
        loaded = pyo.value(obj.expr, exception=False)
        if loaded is not None:
            loaded = float(loaded)
            if objective is None or abs(loaded - objective) > REL_TOL * max(1.0, abs(loaded)):
                notes.append(f"{solver} reported objective {objective!r}; the loaded solution has {loaded!r}")
                confirmed = False
            objective = loaded
    rec.see(incumbent=None if not confirmed or out.objective is None else out.objective,
            bound=out.bound)  # the trace ends where the run did (Recorder adds the offset)
    notes.extend(rec.worse)
    t3 = time.perf_counter()
    status = "interrupted" if rec.error is not None else out.status
    result = MipResult(
        solver=solver, version=s.version(), status=status, solver_status=out.solver_status,
        objective=objective, bound=bound, nodes=out.nodes,
        proven_optimal=status == "optimal" and rel_gap == 0 and confirmed and out.x is not None,
        export_s=t1 - t0, solve_s=t2 - t1, load_s=t3 - t2, trace=tuple(rec.points),
        num_rows=rows, num_cols=ncols, num_integers=nint, options=opts, start=start_note,
        start_objective=start_obj, notes=tuple(notes), root_bound=rec.root_bound(bound),
    )
    if rec.error is not None:
        raise rec.error
    return result


def max_violation(model: pyo.ConcreteModel) -> float:
    """The largest violation of an active row or a variable bound at the variables' values (a check for tests).

    Every active constraint's body is evaluated, so this costs about as much as
    building the model; a row with a variable that has no value counts as infinitely violated.
    """
    worst = 0.0
    for v in model.component_data_objects(pyo.Var, active=True):
        if v.value is None:
            continue
        lb, ub = v.bounds
        worst = max(worst, (lb - v.value) if lb is not None else 0.0, (v.value - ub) if ub is not None else 0.0)
    for c in model.component_data_objects(pyo.Constraint, active=True):
        body = pyo.value(c.body, exception=False)
        if body is None:
            return float("inf")
        lo, up = pyo.value(c.lower), pyo.value(c.upper)
        worst = max(worst, (lo - body) if lo is not None else 0.0, (body - up) if up is not None else 0.0)
    return float(worst)
