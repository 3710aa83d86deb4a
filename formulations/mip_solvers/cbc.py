"""CBC through the ``mip`` package (its cbcbox build of CBC), reading the MPS file of the export.

``mip`` reads the file (``Cbc_readMps``; its one-line notice on stdout is
silenced), keeps the column names, and runs ``Cbc_solve`` with its own
defaults. Options: ``max_mip_gap``, ``max_mip_gap_abs``, ``threads``,
``optimize(max_seconds=...)``, and ``Cbc`` integer parameter 16 (elapsed time)
set to 1 so that the time limit is wall clock, as for HiGHS and SCIP (CBC
counts CPU time by default, which on a loaded machine lets it run past the
limit). Solver-specific ``options`` go to ``Cbc_setParameter`` as strings.

Trace: CBC's progress callback (``Cbc_setProgressCallback`` of the cbcbox
build's C interface, which ``mip`` 2.0 does not wrap: its own
``store_search_progress_log`` calls a function that build no longer has),
declared here through cffi on the library ``mip`` loaded. It reports every
incumbent, every improvement of the dual bound by at least
``progressMinChange`` (set to 0 here), a heartbeat every second and a final
event, each with the best primal and dual values; returning nonzero stops CBC.
Node count and version come from the same library (``Cbc_getNodeCount``,
``Cbc_getVersion``; the cbcbox build calls itself ``devel``, so the version
reported is that of the ``cbcbox`` package).

A start is the integer columns' values (``Model.start``); CBC fixes them and
solves the LP for the continuous ones.

CBC returns ``Cbc_getColSolution``; the outcome compares its objective with the
best incumbent the progress callback reported and notes a difference (CBC's
preprocessing has been seen to lose its best solution; see the base module).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from formulations.mip_solvers.base import Export, MipSolver, Outcome, Recorder, quiet_fd

_CDEF = """
typedef struct { int struct_size; int kind; double seconds; double primal; double dual; double gap;
                 int nodes; int has_incumbent; int has_bound; const char *source; } Cbc_ProgressInfo;
typedef int (*cbc_progress_info_callback)(void *model, const Cbc_ProgressInfo *info, void *appData);
void Cbc_setProgressCallback(void *model, cbc_progress_info_callback cb, void *appData);
int Cbc_getNodeCount(void *model);
const char *Cbc_getVersion(void);
int Cbc_isSecondsLimitReached(void *model);
int Cbc_secondaryStatus(void *model);
const double *Cbc_getColSolution(void *model);
void Cbc_setParameter(void *model, const char *name, const char *value);
"""
_LIB: list = []  # [(ffi, lib)] once loaded
ELAPSED_TIME = 16  # Cbc IntParam: 1 = wall clock


def _system_fortran_first() -> None:
    """Load the system's Fortran runtime, if there is one, before ``mip`` loads cbcbox's.

    cbcbox ships an older ``libgfortran.so.5``; once it is in a process, a later
    import of cyipopt (Debian's Ipopt, whose MUMPS needs ``GFORTRAN_10``) fails.
    The system's runtime is the newer one and serves cbcbox's libraries as well
    (the soname is loaded once per process).
    """
    import ctypes

    try:
        ctypes.CDLL("libgfortran.so.5", mode=ctypes.RTLD_GLOBAL)
    except OSError:  # no system runtime: nothing to keep apart
        pass


def _lib():
    if not _LIB:
        import cffi

        _system_fortran_first()
        from mip.cbc import libfile

        ffi = cffi.FFI()
        ffi.cdef(_CDEF)
        _LIB.append((ffi, ffi.dlopen(libfile)))
    return _LIB[0]


class CbcSolver(MipSolver):
    name = "cbc"
    package = "mip"
    extra = "cbc"

    @classmethod
    def _missing_more(cls) -> str | None:
        try:
            _system_fortran_first()
            import mip.cbc

            if not mip.cbc.has_cbc:
                return "the mip package could not load its CBC library (cbcbox); reinstall: pip install -e '.[cbc]'"
            _lib()[1].Cbc_setProgressCallback  # noqa: B018  (resolves the symbol)
        except (ImportError, AttributeError, OSError) as exc:
            return f"mip's CBC library lacks what is needed here ({exc}); install: pip install -e '.[cbc]'"
        return None

    def __init__(self) -> None:
        _system_fortran_first()
        import mip

        self._mip = mip
        self.m = mip.Model(solver_name="CBC")
        self.m.verbose = 0
        self.ffi, self.lib = _lib()
        self.time_limit: float | None = None
        self.rec: Recorder | None = None

    def _ptr(self):
        from mip.cbc import ffi as mffi

        return self.ffi.cast("void *", int(mffi.cast("uintptr_t", self.m.solver._model)))

    def version(self) -> str:
        from importlib.metadata import PackageNotFoundError, version

        try:
            box = version("cbcbox")
        except PackageNotFoundError:
            box = "?"
        own = self.ffi.string(self.lib.Cbc_getVersion()).decode()
        return f"CBC {own} (cbcbox {box}, mip {self._mip.__version__})"

    def load(self, export: Export, path: str | None) -> list[str]:
        with quiet_fd(1):
            self.m.read(path)
        self.names = [v.name for v in self.m.vars]
        self.ptr = self._ptr()
        return self.names

    def sizes(self) -> tuple[int, int, int]:
        return self.m.num_rows, self.m.num_cols, self.m.num_int

    def configure(self, *, time_limit: float | None, rel_gap: float, abs_gap: float, threads: int | None,
                  options: Mapping[str, Any]) -> None:
        from mip.cbc import cbclib

        m = self.m
        m.max_mip_gap = float(rel_gap)
        m.max_mip_gap_abs = float(abs_gap)
        if threads is not None:
            m.threads = int(threads)
        self.time_limit = time_limit
        cbclib.Cbc_setIntParam(m.solver._model, ELAPSED_TIME, 1)
        self.lib.Cbc_setParameter(self.ptr, b"progressMinChange", b"0")
        for key, value in options.items():
            self.lib.Cbc_setParameter(self.ptr, str(key).encode(), str(value).encode())

    def set_start(self, x: np.ndarray, integer: np.ndarray) -> str:
        vs = self.m.vars
        start = [(vs[j], float(round(x[j]))) for j in np.flatnonzero(integer)]
        self.m.start = start
        return f"integer values of {len(start)} columns given to CBC (Model.start)"

    def run(self, rec: Recorder) -> None:
        ffi = self.ffi

        @ffi.callback("int (void *, const Cbc_ProgressInfo *, void *)")
        def progress(_model, info, _data) -> int:
            try:
                inc = float(info.primal) if info.has_incumbent else None
                rec.see(incumbent=inc, bound=float(info.dual) if info.has_bound else None)
            except Exception as exc:  # noqa: BLE001  (must not escape into C)
                rec.error = rec.error or exc
            return 1 if rec.stop else 0

        self.rec = rec
        self._keep = progress  # the callback must outlive the run
        self.lib.Cbc_setProgressCallback(self.ptr, progress, ffi.NULL)
        limit = self._mip.INF if self.time_limit is None else float(self.time_limit)
        rec.start()
        try:
            self.status = self.m.optimize(max_seconds=limit)  # silent with verbose = 0
        finally:
            self.lib.Cbc_setProgressCallback(self.ptr, ffi.NULL, ffi.NULL)

    def outcome(self) -> Outcome:
        S = self._mip.OptimizationStatus
        st = self.status
        mip_model = self.m.num_int > 0  # CBC's MIP queries abort the process on an LP (solved by Clp)
        sec = int(self.lib.Cbc_secondaryStatus(self.ptr)) if mip_model else -1
        word = f"{st.name} (secondary status {sec})" if mip_model else st.name
        if st == S.OPTIMAL:
            status = "optimal"
        elif st in (S.INFEASIBLE, S.INT_INFEASIBLE):
            status = "infeasible"
        elif st == S.UNBOUNDED:
            status = "unbounded"
        elif st == S.ERROR:
            status = "error"
        elif mip_model and self.lib.Cbc_isSecondsLimitReached(self.ptr):
            status = "time_limit"
        elif sec == 5:  # stopped by the progress callback
            status = "interrupted"
        elif st in (S.FEASIBLE, S.NO_SOLUTION_FOUND):
            status = "limit"
        else:
            status = "unknown"
        m = self.m
        obj = x = None
        notes: list[str] = []
        if m.num_solutions and m.objective_value is not None:
            n = m.num_cols
            p = self.lib.Cbc_getColSolution(self.ptr)
            if p != self.ffi.NULL:
                x = np.frombuffer(self.ffi.buffer(p, 8 * n), dtype=np.float64).copy()
                obj = float(m.objective_value)
        bound = m.objective_bound
        bound = None if bound is None or not math.isfinite(bound) or abs(bound) >= 1e30 else float(bound)
        if not mip_model:
            bound = obj if status == "optimal" else None
        if status == "infeasible":
            bound = float("inf")
        best = None if self.rec is None else self.rec.incumbent
        if obj is not None and best is not None and self.rec.sense * (obj - best) > 1e-6 * max(1.0, abs(obj)):
            notes.append(f"CBC reported an incumbent of {best!r} during the search but returned a "
                         f"solution of objective {obj!r}; the returned solution is loaded")
        nodes = int(self.lib.Cbc_getNodeCount(self.ptr)) if mip_model else None
        return Outcome(status, word, obj, bound, nodes, x, tuple(notes))
