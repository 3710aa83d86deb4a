"""What every MILP solver of :mod:`formulations.mip_solvers` shares.

One route for every solver: the Pyomo model is written once as free MPS by
Pyomo's own writer (the export of ``benchmarks/cross_check.py``), the solver
reads that file through its Python API, solves it, and the incumbent's column
values are put back into the Pyomo variables **by column name**, through the
writer's symbol map (column ``x17`` is the Pyomo variable the writer called
``x17``; every solver here keeps the names it read). So every solver sees the
same file, and the project's read-back code (``stage_plan_from_model``,
``grid_from_model``) reads any solver's solution as it reads HiGHS's today.

Why MPS and not the LP format, which Pyomo writes twice as fast: CBC (the
cbcbox build that ``mip`` 2.0 loads) misreads Pyomo's LP files. On 24 small
stage models it returned 30 wrong answers from the LP file out of 48 runs
(claimed optima far above the true ones, or solutions that were not the
incumbent it reported) and none from the MPS file of the same models (the
region and joint, lower and upper stage models of ``generate_instance(K, 2, s)``,
K = 4-6, s = 0-1, with CBC's preprocessing on and off).

Quirks of Pyomo's MPS writer that the readers handle, and why they are safe:
the objective sense is written as an ``OBJSENSE`` section (``MAX`` for a
maximisation; HiGHS, SCIP and CBC read it); integrality is written by bound
types (``BV`` binaries, ``LI``/``UI`` integers), not ``MARKER`` lines, so no
reader applies the old convention of a default upper bound 1 to integers; an
integer column without an upper bound gets ``UI 10E20``, which HiGHS and SCIP
take as infinite and CBC as the finite bound 1e21 (the project's models have
binaries only); the objective is the one ``N`` row, written first; a constant
in the objective becomes a column ``ONE_VAR_CONSTANT`` fixed to 1 by an
equality row, which maps to no Pyomo variable and is skipped. Fixed variables
are substituted by the writer, so they are not columns and keep their values;
variables that appear in no active row or objective are not written either and
keep whatever value they had.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyomo.environ as pyo
from pyomo.core.base.var import VarData

__all__ = ["STATUSES", "TracePoint", "MipResult", "Outcome", "Recorder", "MipSolver", "write_mps", "quiet_fd",
           "REL_TOL"]

STATUSES = ("optimal", "time_limit", "infeasible", "unbounded", "interrupted", "limit", "error", "unknown")
"""The common vocabulary of :attr:`MipResult.status`: why the solver stopped.

``optimal``: its optimality test with the gaps that were set passed;
``time_limit``; ``infeasible`` (proven); ``unbounded`` (or infeasible-or-unbounded);
``interrupted`` (by the caller's ``progress`` raising); ``limit`` (another limit:
nodes, solutions, memory); ``error``; ``unknown``. The solver's own word is in
:attr:`MipResult.solver_status`.
"""

REL_TOL = 1e-6  # relative tolerance for "the loaded solution has the objective the solver reported"


@dataclass(frozen=True)
class TracePoint:
    """The best incumbent and the best dual bound known ``t`` seconds into the solve."""

    t: float
    incumbent: float | None
    bound: float | None


@dataclass(frozen=True)
class MipResult:
    """One MILP solve by one solver, after the incumbent was loaded into the Pyomo model.

    ``objective`` is the objective of the *loaded* point, evaluated by Pyomo
    (what the read-back code sees); when it differs from what the solver
    reported by more than 1e-6 relative, ``notes`` says so and
    ``proven_optimal`` is ``False``. ``bound`` is the solver's dual bound
    (``inf`` when infeasibility was proven). ``proven_optimal``: ``status ==
    "optimal"`` with a relative gap of 0 (no ``gap`` given) and the objective
    confirmed. Times: ``export_s`` (writing the MPS file and the solver reading
    it, setting options and the start), ``solve_s`` (the solver's run),
    ``load_s`` (solution values back into Pyomo, objective check). ``trace``
    holds the running best incumbent (non-increasing for a minimisation) and
    dual bound (non-decreasing), one point per change, ``t`` from the start of
    the run; a solver value that went the other way is noted, never recorded.
    """

    solver: str
    version: str
    status: str
    solver_status: str
    objective: float | None
    bound: float | None
    nodes: int | None
    proven_optimal: bool
    export_s: float
    solve_s: float
    load_s: float
    trace: tuple[TracePoint, ...]
    num_rows: int
    num_cols: int
    num_integers: int
    options: Mapping[str, Any] = field(default_factory=dict)
    start: str | None = None  # what became of the MIP start (None: none given)
    start_objective: float | None = None  # the start's objective in the Pyomo model
    notes: tuple[str, ...] = ()

    @property
    def gap(self) -> float | None:
        """``(objective - bound) / |objective|`` (at least 0), or ``None`` if either is missing."""
        if self.objective is None or self.bound is None or not math.isfinite(self.bound) or self.objective == 0:
            return None
        return max(0.0, (self.objective - self.bound) / abs(self.objective))

    @property
    def wall_s(self) -> float:
        return self.export_s + self.solve_s + self.load_s

    @property
    def overhead(self) -> float | None:
        """Time outside the solver's run over the run's time (``None`` for a run of no time)."""
        return (self.export_s + self.load_s) / self.solve_s if self.solve_s > 0 else None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready record (infinite bounds as strings ``"inf"``/``"-inf"``)."""
        fin = lambda x: x if x is None or math.isfinite(x) else ("inf" if x > 0 else "-inf")  # noqa: E731
        return {
            "solver": self.solver, "version": self.version, "status": self.status,
            "solver_status": self.solver_status, "objective": self.objective, "bound": fin(self.bound),
            "gap": self.gap, "nodes": self.nodes, "proven_optimal": self.proven_optimal,
            "export_s": self.export_s, "solve_s": self.solve_s, "load_s": self.load_s,
            "num_rows": self.num_rows, "num_cols": self.num_cols, "num_integers": self.num_integers,
            "options": dict(self.options), "start": self.start, "start_objective": self.start_objective,
            "trace": [[p.t, p.incumbent, fin(p.bound)] for p in self.trace], "notes": list(self.notes),
        }


@dataclass(frozen=True)
class Outcome:
    """What a solver reports after its run, before the values go back into Pyomo."""

    status: str
    solver_status: str
    objective: float | None
    bound: float | None
    nodes: int | None
    x: np.ndarray | None  # column values in the solver's column order
    notes: tuple[str, ...] = ()


class Recorder:
    """Collects the trace from a solver's callbacks and forwards it to ``progress``.

    :meth:`see` takes whatever the solver reports (``None`` or an infinite
    value for "none yet"), keeps the running best of each, appends a
    :class:`TracePoint` when either improves, and calls
    ``progress(incumbent=..., bound=...)``. An exception raised by ``progress``
    is kept (:attr:`error`) and :attr:`stop` turns true: the solver module
    then asks its solver to stop, and :func:`formulations.mip_solvers.solve_model`
    re-raises it after the run.
    """

    def __init__(self, sense: int, progress: Callable[..., None] | None, big: float = 1e20) -> None:
        self.sense = sense  # +1 minimise, -1 maximise
        self.progress = progress
        self.big = big  # a value this large (the solver's infinity) means "none"
        self.points: list[TracePoint] = []
        self.incumbent: float | None = None
        self.bound: float | None = None
        self.t0 = time.perf_counter()
        self.error: BaseException | None = None
        self.worse: list[str] = []

    @property
    def stop(self) -> bool:
        return self.error is not None

    def start(self) -> None:
        self.t0 = time.perf_counter()

    def _better(self, new: float, old: float | None, kind: str) -> bool:
        """``new`` improves on ``old`` (lower incumbent or higher bound, in the minimisation sense)."""
        if old is None:
            return True
        a, b = self.sense * new, self.sense * old
        if kind == "incumbent":
            if a > b + 1e-9 * max(1.0, abs(b)) and len(self.worse) < 5:
                self.worse.append(f"the solver reported incumbent {new!r} after {old!r} (not recorded)")
            return a < b
        if a < b - 1e-9 * max(1.0, abs(b)) and len(self.worse) < 5:
            self.worse.append(f"the solver reported dual bound {new!r} after {old!r} (not recorded)")
        return a > b

    def see(self, incumbent: float | None = None, bound: float | None = None) -> None:
        changed = False
        if incumbent is not None and math.isfinite(incumbent) and abs(incumbent) < self.big:
            if self._better(incumbent, self.incumbent, "incumbent"):
                self.incumbent, changed = float(incumbent), True
        if bound is not None and not math.isnan(bound):
            b = float(bound)
            if abs(b) >= self.big:
                b = math.inf * math.copysign(1.0, b)
            if self.sense * b != -math.inf and self._better(b, self.bound, "bound"):
                self.bound, changed = b, True
        if not changed:
            return
        self.points.append(TracePoint(time.perf_counter() - self.t0, self.incumbent, self.bound))
        if self.progress is not None and self.error is None:
            try:
                self.progress(incumbent=self.incumbent, bound=self.bound)
            except BaseException as exc:  # noqa: BLE001  (kept, the solver stopped, re-raised after the run)
                self.error = exc


class MipSolver(ABC):
    """One solver behind the common route (module docstring); one instance per solve.

    A subclass says which package it needs (``package``, and the extra of
    ``pyproject.toml`` that installs it, ``extra``) and implements reading the
    MPS file, the options, the MIP start, the run with its callbacks feeding a
    :class:`Recorder`, and the outcome.
    """

    name: ClassVar[str]
    package: ClassVar[str]  # the module to import
    extra: ClassVar[str]  # the pyproject extra that installs it

    @classmethod
    def missing(cls) -> str | None:
        """``None`` if the solver can run here, else why not and how to install it."""
        import importlib

        try:
            importlib.import_module(cls.package)
        except ImportError as exc:
            return (f"{cls.package} is not installed ({exc}); install the extra: "
                    f"pip install -e '.[{cls.extra}]' (or bash install.sh, which installs all extras)")
        return cls._missing_more()

    @classmethod
    def _missing_more(cls) -> str | None:
        return None

    @abstractmethod
    def version(self) -> str: ...

    @abstractmethod
    def read(self, path: str) -> list[str]:
        """Read the MPS file; return the column names in the solver's column order."""

    @abstractmethod
    def sizes(self) -> tuple[int, int, int]:
        """``(rows, columns, integer columns)`` of the model read."""

    @abstractmethod
    def configure(self, *, time_limit: float | None, rel_gap: float, abs_gap: float, threads: int | None,
                  options: Mapping[str, Any]) -> None: ...

    @abstractmethod
    def set_start(self, x: np.ndarray, integer: np.ndarray) -> str:
        """Give the solver a start (every column's value; ``integer`` marks integer columns); say what happened."""

    @abstractmethod
    def run(self, rec: Recorder) -> None: ...

    @abstractmethod
    def outcome(self) -> Outcome: ...


def write_mps(model: pyo.ConcreteModel, path: str | Path, *, symbolic: bool = False) -> dict[str, VarData]:
    """Write ``model`` as free MPS with Pyomo's writer; return column name -> Pyomo variable.

    ``symbolic=False`` names columns ``x1, x2, ...`` (as ``benchmarks/cross_check.py``
    does: short, always valid MPS names); ``True`` uses the Pyomo names
    (``q[0,1,0]`` becomes ``q(0_1_0)``), for files meant to be read by people.
    The symbol map is not stored on the model (``model.write`` would keep one
    per call).
    """
    from pyomo.repn.plugins.mps import ProblemWriter_mps

    _, smap = ProblemWriter_mps()(model, str(path), lambda _: True, {"symbolic_solver_labels": symbolic})
    return {name: obj for name, obj in smap.bySymbol.items() if isinstance(obj, VarData)}


@contextlib.contextmanager
def quiet_fd(fd: int = 1) -> Iterator[None]:
    """Silence a C library's prints to file descriptor ``fd`` (CBC's reader prints a line per file)."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    try:
        saved = os.dup(fd)
    except OSError:  # no such descriptor (an embedded interpreter): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
