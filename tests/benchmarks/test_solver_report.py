"""The solvers-side-by-side report on hand-made rows whose answers are known."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from benchmarks.solver_report import agreement, overhead_check, primal_integrals, solver_runs, solver_summary


def _row(instance, label, *, status="optimal", proven=True, objective=10.0, bound=10.0, wall=2.0, overhead=0.1,
         trace=None, limit=100.0):
    run = {"solver": label.split("/")[1], "solver_version": "x", "status": status, "proven_optimal": proven,
           "objective": objective, "bound": bound, "wall_s": wall, "overhead_s": overhead, "build_s": 0.0,
           "plan_verdict": "feasible", "trace": trace or [[0.5, objective, bound]], "nodes": 1}
    return {"key": f"{instance}{label}", "instance": instance, "K": 4, "M": 2, "label": label, "status": "ok",
            "time_limit_s": limit, "extra": json.dumps({"runs": [run]})}


def test_summary_counts_unsolved_at_the_limit_and_twice_it():
    df = pd.DataFrame([_row("a", "m/highs", wall=2.1, overhead=0.1), _row("b", "m/highs", wall=4.1, overhead=0.1),
                       _row("a", "m/scip", status="time_limit", proven=False, objective=12.0, bound=8.0, wall=100.0,
                            overhead=0.0),
                       _row("b", "m/scip", wall=8.2, overhead=0.2)])
    runs = solver_runs(df)
    assert list(runs["solve_s"]) == pytest.approx([2.0, 100.0, 4.0, 8.0])
    s = solver_summary(runs, shift=10.0).set_index("solver")
    assert s.loc["highs", "proven"] == 2 and s.loc["scip", "proven"] == 1 and s.loc["scip", "time_limit"] == 1
    assert s.loc["highs", "par2_s"] == pytest.approx(3.0)
    assert s.loc["scip", "par2_s"] == pytest.approx((200.0 + 8.0) / 2)
    assert s.loc["scip", "sgm_s"] == pytest.approx(math.sqrt(110.0 * 18.0) - 10.0)


def test_agreement_finds_a_bound_above_a_proven_optimum():
    df = pd.DataFrame([_row("a", "m/highs", objective=10.0, bound=10.0),
                       _row("a", "m/scip", objective=10.0 + 1e-7, bound=10.0 + 1e-7),  # agrees to 1e-6
                       _row("a", "m/cbc", status="time_limit", proven=False, objective=11.0, bound=10.5)])
    agr = agreement(solver_runs(df))
    bad = agr[~(agr["bound_ok"] & agr["incumbent_ok"])]
    assert len(agr) == 4  # two proven optima, each against the two others
    assert set(zip(bad["proven_by"], bad["other"])) == {("highs", "cbc"), ("scip", "cbc")}  # cbc's bound 10.5 > 10


def test_primal_integral_and_overhead():
    df = pd.DataFrame([_row("a", "m/highs", objective=10.0, trace=[[2.0, 20.0, 5.0], [4.0, 10.0, 10.0]],
                            wall=40.0, overhead=1.0, limit=10.0),
                       _row("a", "m/scip", objective=10.0, trace=[[1.0, 10.0, 10.0]], wall=12.0, overhead=2.0,
                            limit=10.0)])
    runs = solver_runs(df)
    pi = primal_integrals(runs)
    # highs: gap 1 until t=2, (20 - 10) / 20 = 0.5 until t=4, then 0: 2 + 1 = 3; scip: 1
    assert list(pi) == pytest.approx([3.0, 1.0])
    oh = overhead_check(runs).set_index("solver")
    assert oh.loc["highs", "max_ratio"] == pytest.approx(1.0 / 39.0) and oh.loc["scip", "over_10pct"] == 1
