"""What every MILP solver of :mod:`formulations.mip_solvers` shares.

**The export.** The Pyomo model is built into a HiGHS model by Pyomo's own
HiGHS interface (``pyomo.contrib.solver``'s persistent ``highs``: exactly what
the project's HiGHS solves did before this package, rows and columns in the
same order), with column ``j`` known to be the Pyomo variable the interface
mapped to ``j``. HiGHS solves that object as it is; SCIP and CBC read it as the
free MPS file HiGHS writes (``Highs.writeModel``), whose columns carry the
names ``x0, x1, ...`` set here, so a solution comes back **by column name**.
The objective's constant is taken out of the model before writing and added
back to every value reported (CBC's MPS reader drops an objective offset; the
project's models have none). So every solver solves the same rows and columns
in the same order, HiGHS's solves behave as before (same node counts), and
the project's read-back code (``stage_plan_from_model``, ``grid_from_model``)
reads any solver's solution.

Why not Pyomo's own writers: with Pyomo's MPS writer (the export of
``benchmarks/cross_check.py``) the rows and columns come in another order, and
HiGHS took 1.07 to 1.75 times as long on each of five stage models of K 6-8
(other node counts, same optima: performance variability, but all five the
same way, and the project's HiGHS results would no longer reproduce); Pyomo's LP format is misread by CBC (the cbcbox build that
``mip`` 2.0 loads): on 24 small stage models (region and joint, lower and upper,
``generate_instance(K, 2, s)``, K = 4-6, s = 0-1, preprocessing on and off) it
gave 30 wrong answers in 48 runs from the LP file (claimed optima above the true
ones, or returned solutions that were not its incumbent) and none from an MPS
file of the same models.

HiGHS's MPS file, as the readers take it: ``OBJSENSE`` ``MAX`` for a
maximisation; integers between ``MARKER`` lines and with explicit bounds
(``BV`` binaries, ``LI``/``UI`` integers; an integer without an upper bound has
none written, and no reader applies the old default bound of 1); ranged rows
through ``RANGES``; fixed variables as ``FX`` columns (the interface treats a
fixed variable as a parameter: its column is fixed, its value enters the
right-hand sides). Variables in no active row and not in the objective are not
columns and keep whatever value they had.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyomo.environ as pyo
from pyomo.core.base.var import VarData

from seamless.highs import quiet_fd

__all__ = ["STATUSES", "TracePoint", "MipResult", "Outcome", "Recorder", "MipSolver", "Export", "export_model",
           "write_mps", "quiet_fd", "REL_TOL"]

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
    root_bound: float | None = None  # the dual bound when the search left the root (solvers that report nodes)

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
            "root_bound": fin(self.root_bound),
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

    def __init__(self, sense: int, progress: Callable[..., None] | None, big: float = 1e20,
                 offset: float = 0.0) -> None:
        self.sense = sense  # +1 minimise, -1 maximise
        self.offset = offset  # added to every value seen (the objective constant the solver does not see)
        self.progress = progress
        self.big = big  # a value this large (the solver's infinity) means "none"
        self.points: list[TracePoint] = []
        self.incumbent: float | None = None
        self.bound: float | None = None
        self.t0 = time.perf_counter()
        self.error: BaseException | None = None
        self.worse: list[str] = []
        self.root: float | None = None  # the bound heard last while no node had been searched
        self.nodes_heard = False  # the solver reports node counts
        self.left_root = False  # ... and reported one above 0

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

    def root_bound(self, final: float | None) -> float | None:
        """The dual bound when the search left the root node (``final`` if it never did; ``None``
        if the solver reports no node counts)."""
        if not self.nodes_heard:
            return None
        return self.root if self.left_root else final

    def see(self, incumbent: float | None = None, bound: float | None = None, nodes: int | None = None) -> None:
        """Take a solver's values (without the offset; ``None`` or a huge value: none).

        ``nodes``, where the solver says it, is the number of nodes searched so
        far: the bound heard while it is 0 is the root bound.
        """
        if nodes is not None:
            self.nodes_heard = True
            if nodes > 0:
                self.left_root = True
            elif not self.left_root and bound is not None and math.isfinite(bound) and abs(bound) < self.big:
                self.root = float(bound) + self.offset
        changed = False
        if incumbent is not None and math.isfinite(incumbent) and abs(incumbent) < self.big:
            incumbent = float(incumbent) + self.offset
            if self._better(incumbent, self.incumbent, "incumbent"):
                self.incumbent, changed = incumbent, True
        if bound is not None and not math.isnan(bound):
            b = float(bound)
            b = math.inf * math.copysign(1.0, b) if abs(b) >= self.big else b + self.offset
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
    ``pyproject.toml`` that installs it, ``extra``) and implements loading the
    model, the options, the MIP start, the run with its callbacks feeding a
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

    reads_file: ClassVar[bool] = True  # needs the MPS file (else takes the HiGHS model itself)

    @abstractmethod
    def load(self, export: Export, path: str | None) -> list[str]:
        """Take the model (``export``, or the MPS file at ``path``); return the column names in the solver's order."""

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


@dataclass
class Export:
    """A Pyomo model built into HiGHS (module docstring), with its column map."""

    highs: Any  # highspy.Highs holding the model, objective offset removed
    columns: list[VarData]  # column j -> the Pyomo variable
    names: list[str]  # column j's name in the MPS file
    offset: float  # the objective's constant, added back to every value reported

    def write(self, path: str | Path) -> None:
        """Write the model as free MPS (HiGHS's writer)."""
        import highspy

        status = self.highs.writeModel(str(path))
        if status == highspy.HighsStatus.kError:
            raise RuntimeError(f"HiGHS could not write {path}")


def export_model(model: pyo.ConcreteModel, *, symbolic: bool = False) -> Export:
    """Build ``model`` into a HiGHS model through Pyomo's HiGHS interface; name its columns.

    Columns are named ``x0, x1, ...`` (``symbolic=False``) or by Pyomo's text
    labels (``q[0,1,0]`` becomes ``q(0_1_0)``; rows too), for files meant to be
    read by people. The objective's constant is removed from the HiGHS model
    and returned as ``offset``.
    """
    from pyomo.contrib.solver.common.factory import SolverFactory

    opt = SolverFactory("highs")
    opt.set_instance(model)
    h = opt._solver_model  # the interface's own model and its column map
    h.setOptionValue("output_flag", False)
    cols: list[VarData | None] = [None] * h.getNumCol()
    for vid, j in opt._pyomo_var_to_solver_var_map.items():
        cols[j] = opt._vars[vid][0]
    if any(v is None for v in cols):
        raise RuntimeError("Pyomo's HiGHS interface left a column without a variable")
    if symbolic:
        from pyomo.core.base.label import TextLabeler

        lab = TextLabeler()
        names = [lab(v) for v in cols]
        for i, con in opt._solver_con_to_pyomo_con_map.items():
            h.passRowName(int(i), lab(con))
    else:
        names = [f"x{j}" for j in range(len(cols))]
    for j, name in enumerate(names):
        h.passColName(j, name)
    offset = float(h.getLp().offset_)
    if offset:
        h.changeObjectiveOffset(0.0)
    return Export(h, cols, names, offset)


def write_mps(model: pyo.ConcreteModel, path: str | Path, *, symbolic: bool = False) -> Export:
    """Write ``model`` as the free MPS file the solvers read (:func:`export_model`); returns the export.

    The file has no objective constant: add ``export.offset`` to its optimum.
    """
    exp = export_model(model, symbolic=symbolic)
    exp.write(path)
    return exp


