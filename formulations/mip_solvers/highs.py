"""HiGHS through highspy, on the HiGHS model Pyomo's interface built (:mod:`formulations.mip_solvers.base`).

No file: the solver is the ``Highs`` object of the export, as the project's
HiGHS solves through ``pyomo.contrib.solver`` had it (same rows, columns and
order, so the same search).

Options: ``mip_rel_gap``, ``mip_abs_gap``, ``time_limit`` (wall clock),
``threads`` (through :func:`seamless.highs.highs_threads`, which resets HiGHS's
global scheduler when the count changes), output off. Trace: the callback for
improving solutions (each new incumbent's objective) and the MIP interrupt
callback, which HiGHS calls throughout the search with its current primal and
dual bounds and node count (the MIP logging callback would need the log switched
on); the last bound it reports before the first node is searched is the root bound. A start
is a full column vector given to ``Highs.setSolution``; HiGHS checks it and,
when it breaks a row, fixes its integer values and solves the LP for the rest.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from formulations.mip_solvers.base import Export, MipSolver, Outcome, Recorder

_STATUS = {
    "kOptimal": "optimal", "kTimeLimit": "time_limit", "kInfeasible": "infeasible",
    "kUnbounded": "unbounded", "kUnboundedOrInfeasible": "unbounded", "kInterrupt": "interrupted",
    "kHighsInterrupt": "interrupted", "kIterationLimit": "limit", "kSolutionLimit": "limit",
    "kObjectiveBound": "limit", "kObjectiveTarget": "limit", "kMemoryLimit": "limit",
    "kModelError": "error", "kSolveError": "error", "kPresolveError": "error", "kPostsolveError": "error",
    "kLoadError": "error", "kModelEmpty": "optimal", "kNotset": "unknown", "kUnknown": "unknown",
}


class HighsSolver(MipSolver):
    name = "highs"
    package = "highspy"
    extra = "all"  # a core dependency; never missing after an install
    reads_file = False

    def __init__(self) -> None:
        import highspy

        self._hs = highspy
        self.threads: int | None = None

    def version(self) -> str:
        return str(self.h.version())

    def load(self, export: Export, path: str | None) -> list[str]:
        self.h = export.highs
        self.h.setOptionValue("output_flag", False)
        self.lp = self.h.getLp()
        return list(export.names)

    def sizes(self) -> tuple[int, int, int]:
        integ = self.lp.integrality_
        n_int = sum(1 for t in integ if t != self._hs.HighsVarType.kContinuous) if len(integ) else 0
        return self.h.getNumRow(), self.h.getNumCol(), n_int

    def configure(self, *, time_limit: float | None, rel_gap: float, abs_gap: float, threads: int | None,
                  options: Mapping[str, Any]) -> None:
        from seamless.highs import highs_threads

        self.threads = highs_threads(threads)
        if threads is not None:
            self.h.setOptionValue("threads", int(threads))
        if time_limit is not None:
            self.h.setOptionValue("time_limit", float(time_limit))
        self.h.setOptionValue("mip_rel_gap", float(rel_gap))
        self.h.setOptionValue("mip_abs_gap", float(abs_gap))
        for key, value in options.items():
            if self.h.setOptionValue(key, value) == self._hs.HighsStatus.kError:
                raise ValueError(f"HiGHS refused option {key} = {value!r}")

    def set_start(self, x: np.ndarray, integer: np.ndarray) -> str:
        sol = self._hs.HighsSolution()
        sol.col_value = [float(v) for v in x]
        sol.value_valid = True
        status = self.h.setSolution(sol)
        return "given to HiGHS (setSolution, every column)" + ("" if status == self._hs.HighsStatus.kOk
                                                                 else f"; HiGHS answered {status.name}")

    def run(self, rec: Recorder) -> None:
        def improving(e) -> None:
            rec.see(incumbent=e.data_out.objective_function_value, bound=e.data_out.mip_dual_bound)
            if rec.stop:
                e.interrupt()

        def interrupt(e) -> None:
            d = e.data_out
            rec.see(incumbent=d.mip_primal_bound, bound=d.mip_dual_bound, nodes=int(d.mip_node_count))
            if rec.stop:
                e.interrupt()

        self.h.cbMipImprovingSolution.subscribe(improving)
        self.h.cbMipInterrupt.subscribe(interrupt)
        rec.start()
        try:
            self.h.run()
        finally:
            self.h.cbMipImprovingSolution.unsubscribe(improving)
            self.h.cbMipInterrupt.unsubscribe(interrupt)

    def outcome(self) -> Outcome:
        ms = self.h.getModelStatus()
        word = ms.name
        status = _STATUS.get(word, "unknown")
        info = self.h.getInfo()
        has_sol = info.primal_solution_status == 2  # kSolutionStatusFeasible
        obj = float(info.objective_function_value) if has_sol else None
        if self.sizes()[2] == 0:  # an LP: its optimum is its own bound
            bound, nodes = (obj if status == "optimal" else None), None
        else:
            bound = float(info.mip_dual_bound)
            nodes = int(info.mip_node_count) if info.mip_node_count >= 0 else None
        if status == "infeasible":
            bound = float("inf")
        x = np.asarray(self.h.getSolution().col_value, dtype=float) if has_sol else None
        return Outcome(status, word, obj, bound, nodes, x)
