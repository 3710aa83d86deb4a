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
