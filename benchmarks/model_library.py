"""The model library: the project's MILPs of the gap-table instances as MPS files, with a manifest.

For every instance of the families of a runner config (default
``benchmarks/configs/gaps.toml``: generated K 4-12, M 2-3, seeds 0-1, and the
3 km scenarios with 60 and 120 SNs, seeds 0-2; named as the runner names them),
it writes

- ``p2-region`` and ``p2-joint``: the stage MILP of P2 (docs/model.md section 8),
  ``lower`` variant (circumscribed J-gons, a relaxation: its dual bound is the
  certified lower bound) and ``upper`` variant (inscribed J-gons, a
  restriction), built exactly as ``formulations.solve.solve_stage_milp`` builds
  them before its first solve: its defaults (J = 32, S = K, multi-commodity
  flow, cuts, symmetry breaking, the hover-conflict cut, motion-only stages
  allowed, no ``d_safe``) and, in region mode, ``T_low`` and the proven tour
  bounds of ``heuristics.bound.lower_bound``. (``solve_stage_milp`` then adds
  tangent cuts to the lower variant between re-solves; the file is the model of
  its first round.)
- ``p1-region`` and ``p1-joint``: the time-indexed MILP of P1
  (``formulations.time_milp``), step ``dt`` (default 10 s), with the horizon
  ``solve_time_milp`` builds first (the shortest grid plan of its seed plans) and,
  in region mode, the tour bounds. Its solves start from that seed plan; the file
  holds the model only.

and ``manifest.csv`` (instance, problem, formulation, variant, K, M, rows,
columns, integers, nonzeros, dt, horizon, file, build_s, note), counted by HiGHS
reading each file back, plus a ``README.md`` with the command and versions.
Files are the free MPS that SCIP and CBC read in ``formulations.mip_solvers``
(the model as Pyomo's HiGHS interface builds it, written by HiGHS); columns and
rows carry the Pyomo names (``q(0_1_0)`` is ``q[0,1,0]``) unless ``--numbered``
(``x0, x1, ...`` as in the solvers' route). Any MILP solver reads them,
for example ``highspy.Highs().readModel(path)``, ``pyscipopt.Model().readProblem(path)``
or ``mip.Model().read(path)``.

Run: ``python -m benchmarks.model_library --out DIR [--config TOML] [--dt S]
[--problems p2-region,p2-joint,p1-region,p1-joint] [--max-k K] [--numbered] [--gzip]``.
"""

from __future__ import annotations

import argparse
import gzip
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pyomo.environ as pyo

from seamless.errors import InputError
from seamless.instance import Instance

__all__ = ["PROBLEMS", "library_instances", "library_models", "write_library", "main"]

PROBLEMS = ("p2-region", "p2-joint", "p1-region", "p1-joint")
DEFAULT_CONFIG = Path(__file__).parent / "configs" / "gaps.toml"
COLUMNS = ["instance", "problem", "formulation", "variant", "K", "M", "rows", "columns", "integers", "nonzeros",
           "dt", "horizon", "file", "build_s", "note"]


def library_instances(config: str | Path = DEFAULT_CONFIG, max_k: int | None = None) -> list[Instance]:
    """The instances of a runner config's families, named and built as the runner does."""
    from benchmarks.config import load_config
    from benchmarks.tasks import instance_name, make_instance, recipes

    out = []
    for fam in load_config(config).instances:
        for recipe, pname, _ in recipes(fam):
            inst = make_instance(recipe, instance_name(recipe, fam.family, pname))
            if max_k is None or inst.num_cps <= max_k:
                out.append(inst)
    return out


def library_models(instance: Instance, problems: tuple[str, ...] = PROBLEMS, dt: float = 10.0
                   ) -> Iterator[tuple[str, str, str, pyo.ConcreteModel | None, dict]]:
    """``(problem, formulation, variant, model, extra)`` for each model of ``instance``.

    ``model`` is ``None`` (with ``extra["note"]`` saying why) when the
    time-indexed model has no horizon (no seed plan fits the grid).
    """
    from formulations.stage_milp import MilpOptions, build_stage_milp
    from formulations.time_milp import TimeMilpOptions, build_time_milp
    from formulations.time_solve import _seed_grids
    from heuristics.bound import lower_bound

    lb = lower_bound(instance)
    tour = tuple(u.tour_lower_bound for u in lb.per_uav)
    for problem in problems:
        assignment = problem.split("-")[1]
        if problem.startswith("p2"):
            base = MilpOptions(assignment=assignment, stages=max(instance.num_cps, 1))
            if assignment == "region":
                base = replace(base, t_low=lb.t_low, tour_bounds=tour)
            for variant in ("lower", "upper"):
                t0 = time.perf_counter()
                sm = build_stage_milp(instance, replace(base, variant=variant))
                yield problem, "stage-milp", variant, sm.model, {"build_s": time.perf_counter() - t0}
        else:
            opts = TimeMilpOptions(dt=dt, assignment=assignment)
            if assignment == "region":
                opts = replace(opts, tour_bounds=tour)
            t0 = time.perf_counter()
            notes: list[str] = []
            seeds = _seed_grids(instance, opts, None, notes)
            variant = f"dt{dt:g}"
            if not seeds:
                yield problem, "time-milp", variant, None, {"dt": dt, "note": "no grid-feasible seed plan: no horizon"}
                continue
            N = seeds[0].num_steps
            tm = build_time_milp(instance, opts, N)
            yield problem, "time-milp", variant, tm.model, {"dt": dt, "horizon": N, "build_s": time.perf_counter() - t0,
                                                            "note": f"horizon from {seeds[0].source}"}


def _count(path: Path) -> dict:
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.readModel(str(path))
    lp = h.getLp()
    ints = sum(1 for t in lp.integrality_ if t != highspy.HighsVarType.kContinuous) if len(lp.integrality_) else 0
    return {"rows": h.getNumRow(), "columns": h.getNumCol(), "integers": ints, "nonzeros": h.getNumNz()}


def write_library(instances: list[Instance], out: str | Path, *, problems: tuple[str, ...] = PROBLEMS,
                  dt: float = 10.0, symbolic: bool = True, compress: bool = False,
                  say: Callable[[str], None] | None = print) -> pd.DataFrame:
    """Write every model of every instance under ``out`` and ``out/manifest.csv``; returns the manifest.

    Files are ``out/<problem>/<instance>-<variant>.mps`` (``.mps.gz`` with
    ``compress``). The manifest is rewritten after each file, so a run that is
    stopped leaves a manifest of what it wrote.
    """
    from formulations.mip_solvers import write_mps

    bad = [p for p in problems if p not in PROBLEMS]
    if bad:
        raise InputError("problems", ",".join(bad), f"expected some of {', '.join(PROBLEMS)}")
    if not (isinstance(dt, (int, float)) and dt > 0):
        raise InputError("dt", dt, "the step must be a positive number of seconds")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for inst in instances:
        for problem, formulation, variant, model, extra in library_models(inst, problems, dt):
            row = {"instance": inst.name, "problem": problem, "formulation": formulation, "variant": variant,
                   "K": inst.num_cps, "M": inst.num_uavs, "dt": extra.get("dt"), "horizon": extra.get("horizon"),
                   "build_s": extra.get("build_s"), "note": extra.get("note", "")}
            if model is not None:
                path = out / problem / f"{inst.name}-{variant}.mps"
                path.parent.mkdir(parents=True, exist_ok=True)
                exp = write_mps(model, path, symbolic=symbolic)
                row.update(_count(path))
                if exp.offset:
                    row["note"] = (row["note"] + "; " if row["note"] else "") + f"objective constant {exp.offset!r} not in the file"
                if compress:
                    with open(path, "rb") as src, gzip.open(f"{path}.gz", "wb") as dst:
                        shutil.copyfileobj(src, dst)
                    path.unlink()
                    path = Path(f"{path}.gz")
                row["file"] = str(path.relative_to(out))
            rows.append(row)
            pd.DataFrame(rows, columns=COLUMNS).to_csv(out / "manifest.csv", index=False)
            if say is not None:
                say(f"{inst.name} {problem} {variant}: " + (f"{row['rows']} rows, {row['columns']} columns, "
                                                             f"{row['integers']} integers" if model is not None
                                                             else row["note"]))
    return pd.DataFrame(rows, columns=COLUMNS)


def _readme(args: argparse.Namespace, argv: list[str], df: pd.DataFrame) -> str:
    from benchmarks.environment import environment_markdown

    return "\n".join([
        "# Model library", "",
        f"Command: `python -m benchmarks.model_library {' '.join(argv)}`.", "",
        f"{int(df['file'].notna().sum())} MPS files of {df['instance'].nunique()} instances "
        f"({', '.join(sorted(df['problem'].unique()))}); `manifest.csv` lists them with their sizes "
        "(rows, columns, integer columns and nonzeros as HiGHS reads the file). What each model is: the docstring "
        "of `benchmarks/model_library.py`. Stage models (P2): `lower` is a relaxation of the stage model (its "
        "optimum and dual bound are lower bounds), `upper` a restriction (its plans keep the exact ranges). "
        f"Time-indexed models (P1): step dt = {args.dt:g} s; their optimum is an upper bound on P1's.", "",
        "## Machine and versions", "", environment_markdown(), "",
    ])


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m benchmarks.model_library", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="directory to write the library to")
    ap.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="runner config whose instances to use")
    ap.add_argument("--dt", type=float, default=10.0, help="step of the time-indexed models (s)")
    ap.add_argument("--problems", default=",".join(PROBLEMS), help="comma-separated subset of " + ",".join(PROBLEMS))
    ap.add_argument("--max-k", type=int, default=None, help="only instances with at most this many CPs")
    ap.add_argument("--numbered", action="store_true", help="name columns x1, x2, ... (as the solvers' route does)")
    ap.add_argument("--gzip", action="store_true", help="write .mps.gz")
    args = ap.parse_args(argv)
    try:
        problems = tuple(p.strip() for p in args.problems.split(",") if p.strip())
        bad = [p for p in problems if p not in PROBLEMS] or ([] if problems else ["(none)"])
        if bad:
            raise InputError("--problems", args.problems, f"expected some of {', '.join(PROBLEMS)}")
        if not args.dt > 0:
            raise InputError("--dt", args.dt, "the step must be a positive number of seconds")
        if args.max_k is not None and args.max_k < 1:
            raise InputError("--max-k", args.max_k, "must be at least 1")
        if not args.config.is_file():
            raise InputError("--config", str(args.config), "no such file")
        instances = library_instances(args.config, args.max_k)
    except InputError as exc:
        print(f"model_library: {exc}", file=sys.stderr)
        return 2
    df = write_library(instances, args.out, problems=problems, dt=args.dt, symbolic=not args.numbered,
                       compress=args.gzip)
    (args.out / "README.md").write_text(_readme(args, argv, df))
    print(f"{int(df['file'].notna().sum())} models written to {args.out} (manifest.csv)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
