"""``seamless solve`` and ``seamless plan``/``bound`` on a tiny instance."""

from __future__ import annotations

import json

from seamless.cli import main
from seamless.generate import generate_instance
from seamless.instance import save_instance


def test_plan_bound_and_solve_json(tmp_path, capsys):
    inst = tmp_path / "inst.json"
    save_instance(generate_instance(4, 2, 0), inst)
    assert main(["plan", str(inst), "--method", "pmtp", "--out", str(tmp_path / "p.json"),
                 "--stage-out", str(tmp_path / "s.json"), "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert {"completion_time", "hover_time", "flight_time", "wall_s"} <= set(plan)
    assert main(["verify", str(inst), str(tmp_path / "s.json")]) == 0
    capsys.readouterr()
    assert main(["bound", str(inst), "--json"]) == 0
    bound = json.loads(capsys.readouterr().out)
    assert bound["certified"] and bound["t_low"] <= plan["completion_time"] + 1e-9
    assert main(["solve", str(inst), "--time-limit", "20", "--out", str(tmp_path / "opt.json"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"status", "lower_bound", "upper_bound", "gap", "wall_s", "options"} <= set(res)
    assert res["status"] == "optimal" and res["lower_bound"] <= res["upper_bound"] <= plan["completion_time"] + 1e-6
    assert res["options"]["assignment"] == "region" and res["options"]["polygon"] == 32
    assert main(["verify", str(inst), str(tmp_path / "opt.json")]) == 0


def test_solve_shows_progress_and_says_why_a_gap_remains(tmp_path, capsys):
    inst = tmp_path / "inst.json"
    save_instance(generate_instance(5, 2, 1), inst)
    # a coarse polygon leaves the sandwich open although every solve finishes
    assert main(["solve", str(inst), "--polygon", "4", "--time-limit", "30", "--no-refine"]) == 0
    cap = capsys.readouterr()
    progress = cap.err.strip().splitlines()
    assert any("T_low" in l for l in progress) and any("lower variant" in l for l in progress)
    assert all(l.startswith("[") and "stage-milp" in l for l in progress)
    if "optimal" not in cap.out.splitlines()[0]:
        assert "why a gap remains: every solve finished; the gap is the polygon sandwich" in cap.out
    assert main(["solve", str(inst), "--polygon", "4", "--time-limit", "30", "--no-refine", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    # a time limit that stops the solve is named as the reason
    big = tmp_path / "big.json"
    save_instance(generate_instance(10, 3, 0), big)
    assert main(["solve", str(big), "--time-limit", "2", "--no-refine", "--quiet", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["status"] == "optimal" or "time limit" in res["gap_reason"]


def test_help_states_every_default_and_problem(capsys):
    import pytest

    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default stage-milp" in text and "P1 on a grid (time-milp)" in text
    assert "--assignment {region,joint} who may serve a CP" in text and "(default region)" in text
    assert "allow stages that serve nothing (off: exactly eq. 24) (default on)" in text


def test_stage_out_without_a_stage_plan_is_refused(tmp_path, capsys):
    inst = tmp_path / "inst.json"
    save_instance(generate_instance(4, 2, 0), inst)
    assert main(["plan", str(inst), "--method", "ttp", "--out", str(tmp_path / "p.json"),
                 "--stage-out", str(tmp_path / "s.json")]) == 2
    assert "ttp makes no stage plan" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists() and not (tmp_path / "s.json").exists()
    assert main(["solve", str(inst), "--formulation", "time-milp", "--dt", "20", "--stage-out",
                 str(tmp_path / "s.json")]) == 2
    assert "not a stage plan" in capsys.readouterr().err


def test_time_indexed_step_too_short_is_refused_at_once(tmp_path, capsys):
    import time

    inst = tmp_path / "inst.json"
    save_instance(generate_instance(4, 2, 0), inst)
    t0 = time.perf_counter()
    assert main(["solve", str(inst), "--formulation", "time-milp", "--dt", "1e-6"]) == 2
    assert time.perf_counter() - t0 < 10
    assert "--dt = 1e-06" in capsys.readouterr().err


def test_solver_choice_on_the_command_line(tmp_path, capsys):
    import pytest

    from formulations.mip_solvers import available

    inst = tmp_path / "inst.json"
    save_instance(generate_instance(3, 2, 0), inst)
    optima = {}
    for solver in ("highs", "scip", "cbc"):
        if available(solver) is not None:
            pytest.skip(available(solver))
        assert main(["solve", str(inst), "--solver", solver, "--time-limit", "60", "--quiet", "--json",
                     "--out", str(tmp_path / f"{solver}.json")]) == 0
        res = json.loads(capsys.readouterr().out)
        assert res["status"] == "optimal" and {r["solver"] for r in res["runs"]} == {solver}
        assert main(["verify", str(inst), str(tmp_path / f"{solver}.json")]) == 0
        capsys.readouterr()
        optima[solver] = res["upper_bound"]
    assert max(optima.values()) - min(optima.values()) <= 1e-6 * max(optima.values())
    assert main(["solve", str(inst), "--formulation", "minlp", "--solver", "scip"]) == 2
    assert "--solver = 'scip': not an option of minlp" in capsys.readouterr().err
