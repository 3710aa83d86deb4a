"""The model library (benchmarks/model_library.py): the project's models as MPS files with a manifest."""

from __future__ import annotations

import gzip

import highspy
import pandas as pd
import pytest

from benchmarks.model_library import COLUMNS, PROBLEMS, library_instances, library_models, main, write_library
from formulations.mip_solvers import solve_model
from formulations.milp_solve import solve_milp
from formulations.stage_milp import MilpOptions
from heuristics.bound import lower_bound
from seamless.errors import InputError
from seamless.generate import generate_instance


def highs_optimum(path) -> float:
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("mip_rel_gap", 0.0)
    h.setOptionValue("threads", 1)
    h.readModel(str(path))
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
    return h.getInfo().objective_function_value


def test_library_of_a_tiny_instance(tmp_path):
    inst = generate_instance(3, 2, 0)
    df = write_library([inst], tmp_path, dt=30.0, say=None)
    assert list(df.columns) == COLUMNS
    assert sorted(zip(df.problem, df.variant)) == sorted(
        [(p, v) for p in PROBLEMS[:2] for v in ("lower", "upper")] + [(p, "dt30") for p in PROBLEMS[2:]])
    manifest = pd.read_csv(tmp_path / "manifest.csv")
    assert len(manifest) == 6 and manifest.file.notna().all()
    assert (manifest["rows"] > 0).all() and (manifest["integers"] > 0).all()
    assert (manifest["columns"] > manifest["integers"]).all() and (manifest["nonzeros"] > manifest["rows"]).all()
    assert manifest[manifest.formulation == "time-milp"].horizon.notna().all()
    for f in manifest.file:
        assert (tmp_path / f).is_file()
    # the region upper-variant file is the model the project solves: same optimum as solve_milp's
    lb = lower_bound(inst)
    opts = MilpOptions(variant="upper", t_low=lb.t_low, tour_bounds=tuple(u.tour_lower_bound for u in lb.per_uav))
    run, _ = solve_milp(inst, opts, time_limit=60, threads=1)
    row = manifest[(manifest.problem == "p2-region") & (manifest.variant == "upper")].iloc[0]
    assert highs_optimum(tmp_path / row.file) == pytest.approx(run.objective, rel=1e-6)


def test_time_indexed_file_is_the_built_model(tmp_path):
    inst = generate_instance(2, 2, 0)
    df = write_library([inst], tmp_path, problems=("p1-joint",), dt=30.0, say=None, compress=True)
    (row,) = df.itertuples()
    assert row.file.endswith(".mps.gz")
    plain = tmp_path / "plain.mps"
    plain.write_bytes(gzip.decompress((tmp_path / row.file).read_bytes()))
    _, _, _, model, extra = next(library_models(inst, ("p1-joint",), 30.0))
    assert extra["horizon"] == row.horizon
    res = solve_model(model, "highs", time_limit=60, gap=None, threads=1)
    assert highs_optimum(plain) == pytest.approx(res.objective, rel=1e-6)


def test_instances_are_the_runners():
    insts = library_instances(max_k=4)
    names = [i.name for i in insts]
    assert "gen-k4-m2-s0" in names and all(i.num_cps <= 4 for i in insts)
    assert any(n.startswith("scenario-3km") for n in names)


def test_bad_input(tmp_path, capsys):
    for argv in (["--out", str(tmp_path), "--dt", "-1"], ["--out", str(tmp_path), "--problems", "p3"],
                 ["--out", str(tmp_path), "--config", str(tmp_path / "none.toml")],
                 ["--out", str(tmp_path), "--max-k", "0"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "model_library:" in err
    assert not (tmp_path / "manifest.csv").exists()
    with pytest.raises(InputError):
        write_library([], tmp_path, problems=("p9",))
