"""SCIP through PySCIPOpt, reading the MPS file of the export (:mod:`formulations.mip_solvers.base`).

Options: ``limits/gap``, ``limits/absgap``, ``limits/time`` (SCIP's clock is
the wall clock by default, ``timing/clocktype = 2``), output hidden. SCIP's
tree search is sequential; ``threads`` sets ``lp/threads`` (the LP solver's),
which is all a single SCIP run can use. Trace: an event handler on
``BESTSOLFOUND`` (the new best solution's objective, read from
``getBestSol``: ``getPrimalbound`` is updated only after the event) and
``DUALBOUNDIMPROVED``, and the best values when the handler starts (after
presolve: solutions found before, such as an accepted start, appear then). A start is a full solution when it satisfies the
original problem (``checkSol`` on the original problem), else a partial
solution of its integer values, which SCIP's ``completesol`` heuristic
completes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from formulations.mip_solvers.base import Export, MipSolver, Outcome, Recorder

_STATUS = {
    "optimal": "optimal", "gaplimit": "optimal", "timelimit": "time_limit", "infeasible": "infeasible",
    "unbounded": "unbounded", "inforunbd": "unbounded", "userinterrupt": "interrupted", "terminate": "interrupted",
    "nodelimit": "limit", "totalnodelimit": "limit", "stallnodelimit": "limit", "memlimit": "limit",
    "sollimit": "limit", "bestsollimit": "limit", "restartlimit": "limit", "primallimit": "limit",
    "duallimit": "limit", "unknown": "unknown",
}


class ScipSolver(MipSolver):
    name = "scip"
    package = "pyscipopt"
    extra = "check"

    def __init__(self) -> None:
        import pyscipopt

        self._ps = pyscipopt
        self.m = pyscipopt.Model()
        self.m.hideOutput()

    def version(self) -> str:
        m = self.m
        return f"{m.getMajorVersion()}.{m.getMinorVersion()}.{m.getTechVersion()} (PySCIPOpt {self._ps.__version__})"

    def load(self, export: Export, path: str | None) -> list[str]:
        self.m.readProblem(path)
        self.vars = self.m.getVars()
        return [v.name for v in self.vars]

    def sizes(self) -> tuple[int, int, int]:
        n_int = sum(1 for v in self.vars if v.vtype() != "CONTINUOUS")
        return self.m.getNConss(), len(self.vars), n_int

    def configure(self, *, time_limit: float | None, rel_gap: float, abs_gap: float, threads: int | None,
                  options: Mapping[str, Any]) -> None:
        m = self.m
        if time_limit is not None:
            m.setParam("limits/time", float(time_limit))
        m.setParam("limits/gap", float(rel_gap))
        m.setParam("limits/absgap", float(abs_gap))
        if threads is not None:
            m.setParam("lp/threads", int(threads))
        for key, value in options.items():
            m.setParam(key, value)

    def set_start(self, x: np.ndarray, integer: np.ndarray) -> str:
        m = self.m
        sol = m.createSol()
        for v, val in zip(self.vars, x):
            m.setSolVal(sol, v, float(val))
        if m.checkSol(sol, original=True):
            stored = m.addSol(sol, free=True)
            return "full solution given to SCIP (addSol)" + ("" if stored else "; SCIP did not store it")
        m.freeSol(sol)
        part = m.createPartialSol()
        for v, val, is_int in zip(self.vars, x, integer):
            if is_int:
                m.setSolVal(part, v, float(round(val)))
        m.addSol(part, free=True)
        return "the full start breaks a row of the original problem; its integer values given as a partial solution"

    def run(self, rec: Recorder) -> None:
        ps = self._ps
        kinds = ps.SCIP_EVENTTYPE.BESTSOLFOUND | ps.SCIP_EVENTTYPE.DUALBOUNDIMPROVED

        class Trace(ps.Eventhdlr):
            def eventinit(self) -> None:  # at INITSOLVE: a start or a presolve solution is known by now
                self.model.catchEvent(kinds, self)
                rec.see(incumbent=self.model.getPrimalbound(), bound=self.model.getDualbound())

            def eventexit(self) -> None:
                self.model.dropEvent(kinds, self)

            def eventexec(self, event) -> None:
                m = self.model
                try:  # an exception escaping here becomes a SCIP error that ends the solve
                    if event.getType() == ps.SCIP_EVENTTYPE.BESTSOLFOUND:
                        rec.see(incumbent=m.getSolObjVal(m.getBestSol()), bound=m.getDualbound())
                    else:
                        rec.see(incumbent=m.getPrimalbound(), bound=m.getDualbound())
                except Exception as exc:  # noqa: BLE001
                    rec.error = rec.error or exc
                if rec.stop:
                    m.interruptSolve()

        self.m.includeEventhdlr(Trace(), "seamless_trace", "incumbent and dual bound over time")
        rec.start()
        self.m.optimize()

    def outcome(self) -> Outcome:
        m = self.m
        word = str(m.getStatus())
        status = _STATUS.get(word, "unknown")
        obj = x = None
        if m.getNSols() > 0:
            sol = m.getBestSol()
            obj = float(m.getSolObjVal(sol))
            x = np.array([m.getSolVal(sol, v) for v in self.vars], dtype=float)
        bound = float(m.getDualbound())
        inf = m.infinity()
        if status == "infeasible" or bound >= inf:
            bound = float("inf") if status == "infeasible" else None
        elif bound <= -inf:
            bound = None
        return Outcome(status, word, obj, bound, int(m.getNTotalNodes()), x)
