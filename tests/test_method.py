"""The method interface: one options dataclass per method, and everything generated from it.

A new option is one field: it appears in the command's ``--help``, in bench
configs (checked) and in the settings a bench row records, with no other edit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest

from benchmarks.config import config_from_dict
from benchmarks.worker import execute
from formulations.options import StageMilpOptions
from formulations.solve import StageMilp
from seamless import method as registry
from seamless.cli import main
from seamless.errors import InputError
from seamless.generate import generate_instance
from seamless.instance import save_instance
from seamless.method import Method, Options, Outcome, Progress, get_method, option, register


@dataclass(frozen=True)
class ProbeOptions(Options):
    level: int = option(3, "how hard to probe", low=1, high=9)
    mode: str = option("fast", "how to probe", choices=("fast", "slow"))
    scale: float | None = option(None, "a scale (none: automatic)", above=0)
    secret: str | None = option(None, "a file of the user's", bench=False)


class Probe(Method):
    name = "probe-test"
    summary = "a test method that reports its options as a lower bound"
    command = "solve"
    options_type = ProbeOptions

    def solve(self, instance, options, progress):
        progress.report(bound=float(options.level))
        return Outcome(self.name, "ok", "probed", lower_bound=float(options.level), info={"mode": options.mode},
                       bound_problem="p1-joint")


@dataclass(frozen=True)
class ProbedStageMilpOptions(StageMilpOptions):
    probe_depth: int = option(2, "a new option of the stage MILP", low=0)


class ProbedStageMilp(StageMilp):
    name = "stage-milp-probe-test"
    options_type = ProbedStageMilpOptions


@pytest.fixture
def probes():
    register(Probe)
    register(ProbedStageMilp)
    yield
    for cls in (Probe, ProbedStageMilp):
        registry._REGISTRY.pop(cls.name, None)


def test_options_check_themselves():
    assert ProbeOptions().level == 3 and ProbeOptions(level=4.0).level == 4  # an integral float is an integer
    for bad, field in [({"level": 0}, "level"), ({"level": 2.5}, "level"), ({"level": True}, "level"),
                       ({"mode": "medium"}, "mode"), ({"scale": -1.0}, "scale"), ({"scale": float("nan")}, "scale")]:
        with pytest.raises(InputError) as err:
            ProbeOptions(**bad)
        assert err.value.field == field
    with pytest.raises(InputError, match="unknown option"):
        ProbeOptions.build(nosuch=1)
    assert ProbeOptions.build(ProbeOptions(level=5), mode="slow") == ProbeOptions(level=5, mode="slow")


def test_options_from_a_table_and_a_file(tmp_path):
    assert ProbeOptions.from_mapping({"level": 7}).level == 7
    with pytest.raises(InputError) as err:
        ProbeOptions.from_mapping({"mode": "x"}, "methods[0].options")
    assert err.value.field == "methods[0].options.mode"
    with pytest.raises(InputError) as err:  # not an option a bench config may set
        ProbeOptions.from_mapping({"secret": "f"}, "methods[0].options", bench=True)
    assert err.value.field == "methods[0].options.secret"
    f = tmp_path / "probe.toml"
    f.write_text('level = 8\nmode = "slow"\n')
    assert ProbeOptions.from_file(f) == ProbeOptions(level=8, mode="slow")
    assert ProbeOptions(level=2).to_dict() == {"level": 2, "mode": "fast", "scale": None, "secret": None}


def test_a_new_option_reaches_help_configs_and_rows(probes, tmp_path, capsys):
    # --help: generated flags, with the help text, default, and which methods take them
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    text = capsys.readouterr().out
    assert "--probe-depth" in text and "a new option of the stage MILP" in text
    assert "--level" in text and "how hard to probe" in text and "[probe-test]" in text
    # a bench config takes the option and checks it
    cfg = {"name": "t", "instances": [{"family": "g", "generator": "generate", "K": [2], "M": [1]}],
           "methods": [{"method": "probe-test", "options": {"level": 5}},
                       {"method": "stage-milp-probe-test", "options": {"probe_depth": 4}, "time_limit": 20}]}
    assert config_from_dict(cfg).methods[1].options == {"probe_depth": 4}
    bad = dict(cfg, methods=[{"method": "stage-milp-probe-test", "options": {"probe_depth": -1}}])
    with pytest.raises(InputError) as err:
        config_from_dict(bad)
    assert err.value.field == "methods[0].options.probe_depth"
    # a row records every setting the method ran with
    task = {"key": "k", "config": "t", "family": "g", "recipe": {"generator": "generate", "K": 2, "M": 1, "seed": 0,
                                                                 "params": {}, "name": "gen-k2-m1-s0"},
            "method": "probe-test", "label": "probe-test", "options": {"level": 5}, "time_limit": 10.0,
            "repetition": 0}
    row = execute(task)
    assert row["status"] == "ok" and row["lower_bound"] == 5.0
    assert json.loads(row["settings"]) == {"level": 5, "mode": "fast", "scale": None, "secret": None}
    row = execute(task | {"method": "stage-milp-probe-test", "options": {"probe_depth": 4}})
    settings = json.loads(row["settings"])
    assert row["status"] == "ok" and settings["probe_depth"] == 4 and settings["threads"] == 1
    assert settings["time_limit"] == 5.0  # half the task's limit for each variant's solve


def test_a_flag_the_chosen_method_does_not_take_is_refused(probes, tmp_path, capsys):
    inst = tmp_path / "inst.json"
    save_instance(generate_instance(2, 1, 0), inst)
    assert main(["solve", str(inst), "--formulation", "probe-test", "--level", "4", "--json"]) == 0
    assert main(["solve", str(inst), "--formulation", "probe-test", "--dt", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("seamless solve: error: --dt = 5.0: not an option of probe-test")
    assert main(["solve", str(inst), "--formulation", "probe-test", "--level", "12"]) == 2
    assert "--level = 12: must be >= 1 and <= 9" in capsys.readouterr().err


def test_outcomes_check_themselves():
    with pytest.raises(ValueError, match="lower bound"):
        Outcome("x", "ok", lower_bound=10.0, upper_bound=9.0, bound_problem="p2-region")
    with pytest.raises(ValueError, match="says why"):
        Outcome("x", "failed")
    with pytest.raises(ValueError, match="verifier"):
        Outcome("x", "ok", plan=object(), completion_time=1.0)
    with pytest.raises(ValueError, match="which problem"):
        Outcome("x", "ok", lower_bound=9.0)
    assert Outcome("x", "ok", lower_bound=9.0, upper_bound=10.0, bound_problem="p1-joint").gap == pytest.approx(0.1)


def test_registry():
    names = registry.method_names()
    assert {"pmtp", "ttp", "cstp", "refine", "bound", "stage-milp", "minlp", "time-milp"} <= set(names)
    assert set(registry.method_names("plan")) >= {"pmtp", "ttp", "cstp", "refine"}
    with pytest.raises(InputError) as err:
        get_method("nosuch")
    assert err.value.field == "method" and "pmtp" in err.value.reason
    progress = Progress()
    progress.report(incumbent=5.0, bound=1.0)
    progress(incumbent=6.0, bound=2.0)  # a worse incumbent is not kept; a better bound is
    assert (progress.incumbent, progress.bound) == (5.0, 2.0) and len(progress.trace) == 2


def test_problems_and_which_bound_holds_for_which():
    from seamless.method import bound_holds_for, plan_counts_for

    assert all(bound_holds_for("p1-joint", p) for p in registry.PROBLEMS)  # the widest problem's bound holds everywhere
    assert bound_holds_for("p1-region", "p2-region") and not bound_holds_for("p1-region", "p2-joint")
    assert not bound_holds_for("p2-region", "p1-region")  # T_low-type bounds go down the inclusions, never up
    assert plan_counts_for("p2-region", "p1-joint") and not plan_counts_for("p1-joint", "p2-region")
    assert plan_counts_for("p2-joint", "p1-joint") and not plan_counts_for("p2-joint", "p1-region")
