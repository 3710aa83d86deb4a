"""The hostile files of tests/test_fuzz.py: valid documents and, for every input, what goes wrong."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

from seamless.cli import main
from tests.test_plan import MODEL_PLAN

INSTANCE = {
    "name": "fuzz", "bs": [0.0, 0.0], "num_uavs": 2, "r_u2u": 3350.0, "r_u2b": 3425.0, "v_max": 30.0,
    "d_safe": 30.0, "cps": [{"xy": [1200.0, 800.0], "hover": 23.5, "uav": 0}],
}
STAGE_PLAN = {
    "method": "hand", "assignment": "region",
    "stages": [
        {"xy": [[1200.0, 800.0], [300.0, 200.0]], "serve": [[0, 0]], "tree": [[0, 1], [1, 2]]},
        {"xy": [[600.0, 400.0], [300.0, 200.0]], "serve": [], "tree": [[0, 1], [1, 2]]},
    ],
}
CONFIG = {"area_x": 2000.0, "area_y": 2000.0, "num_sns": 40}
BENCH = 'name = "fuzz"\ntime_limit = 10\n[[instances]]\nfamily = "g"\ngenerator = "generate"\n' \
        'K = [2]\nM = [1]\nseeds = [0]\n[[methods]]\nmethod = "pmtp"\n'
BENCH_YAML = "name: fuzz\ntime_limit: 10\ninstances:\n  - family: g\n    generator: generate\n" \
             "    K: [2]\n    M: [1]\n    seeds: [0]\nmethods:\n  - method: pmtp\n"

BAD_BYTES = b'{"bs": [0, 0], "cps": [\xff\xfe]}'
DEEP = "[" * 100_000 + "]" * 100_000
DEEP_OBJECT = '{"a": ' * 100_000 + "1" + "}" * 100_000
DEEPISH = "[" * 150 + "]" * 150  # parses, but far deeper than any file of the project
MALFORMED = '{"bs": [0, 0],'


def with_value(doc, path, value):
    """A deep copy of ``doc`` with the node at ``path`` (keys and indices) set to ``value``."""
    doc = json.loads(json.dumps(doc))
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return doc


def json_with(doc, path, literal: str) -> str:
    """JSON text of ``doc`` with the node at ``path`` replaced by a raw literal (a 5000-digit integer)."""
    marker = "__FUZZ_MARKER__"
    return json.dumps(with_value(doc, path, marker)).replace(f'"{marker}"', literal)


# -- the input files -------------------------------------------------------------------------
def files(base: Path) -> SimpleNamespace:
    """Every valid and hostile input file, written once under ``base``."""
    f = SimpleNamespace()

    def put(name, content):
        p = base / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
        setattr(f, name.replace(".", "_").replace("-", "_"), p)
        return p

    put("instance.json", json.dumps(INSTANCE))
    put("plan.json", json.dumps(MODEL_PLAN))
    put("stage.json", json.dumps(STAGE_PLAN))
    put("config.json", json.dumps(CONFIG))
    put("bench.toml", BENCH)
    put("bench.yaml", BENCH_YAML)
    f.missing = base / "no-such-file.json"
    f.folder = base / "a-folder"
    f.folder.mkdir()
    # made by seamless itself: a scenario file with its SNs
    assert main(["scenario", "--config", str(f.config_json), "--out", str(base / "sc")]) == 0
    f.scenario = base / "sc" / "scenario.json"
    # run folders for bench-report
    (base / "run-none").mkdir()
    f.run_none = base / "run-none"
    for name, text in (("run-bytes", BAD_BYTES), ("run-malformed", MALFORMED), ("run-deep", DEEP),
                       ("run-shape", "[1, 2]")):
        (base / name).mkdir()
        (base / name / "run.json").write_bytes(text if isinstance(text, bytes) else text.encode())
        setattr(f, name.replace("-", "_"), base / name)
    return f


def generic(doc, number_path):
    """The hostile files every JSON input gets: name -> text or bytes."""
    return {
        "bytes": BAD_BYTES,
        "bytes-in-a-string": json.dumps(doc).encode().replace(b'"', b'"\xc3\x28', 1),
        "deep": DEEP,
        "deep-object": DEEP_OBJECT,
        "deepish": DEEPISH,
        "malformed": MALFORMED,
        "empty": "",
        "not-an-object": "[1, 2, 3]",
        "int-500-digits": json_with(doc, number_path, "9" * 500),
        "int-5000-digits": json_with(doc, number_path, "9" * 5000),
        "nan": json_with(doc, number_path, "NaN"),
        "infinity": json_with(doc, number_path, "1e999"),
        "string-number": json.dumps(with_value(doc, number_path, "12")),
    }


def instances():
    inst = INSTANCE
    cases = generic(inst, ["v_max"])
    cases.update({
        "cps-7": json.dumps(with_value(inst, ["cps"], 7)),
        "cp-7": json.dumps(with_value(inst, ["cps", 0], 7)),
        "cp-xy-text": json.dumps(with_value(inst, ["cps", 0, "xy"], "abc")),
        "cp-xy-3": json.dumps(with_value(inst, ["cps", 0, "xy"], [1, 2, 3])),
        "cp-uav-text": json.dumps(with_value(inst, ["cps", 0, "uav"], "one")),
        "cp-uav-3": json.dumps(with_value(inst, ["cps", 0, "uav"], 3)),
        "cp-hover-negative": json.dumps(with_value(inst, ["cps", 0, "hover"], -1)),
        "no-cps": json.dumps(with_value(inst, ["cps"], [])),
        "num-uavs-100000": json.dumps(with_value(inst, ["num_uavs"], 100_000)),
        "num-uavs-2.5": json.dumps(with_value(inst, ["num_uavs"], 2.5)),
        "num-uavs-huge": json_with(inst, ["num_uavs"], "9" * 400),
        "r-u2b-1e13": json.dumps(with_value(inst, ["r_u2b"], 1e13)),
        "r-u2u-1e13": json.dumps(with_value(inst, ["r_u2u"], 1e13)),
        "cp-at-1e299": json.dumps(with_value(inst, ["cps", 0, "xy"], [1e299, 0.0])),
        "bs-near-1e300": json.dumps(with_value(inst, ["bs"], [1e300, 1e300])),
        "v-max-tiny": json.dumps(with_value(inst, ["v_max"], 1e-300)),
        "hover-1e300": json.dumps(with_value(inst, ["cps", 0, "hover"], 1e300)),
        "name-5": json.dumps(with_value(inst, ["name"], 5)),
        "source-7": json.dumps(with_value(inst, ["source"], 7)),
        "bs-null": json.dumps(with_value(inst, ["bs"], None)),
        "a-plan": json.dumps(MODEL_PLAN),
        "a-stage-plan": json.dumps(STAGE_PLAN),
        "a-scenario": json.dumps({**CONFIG, "sns": [{"xy": [1.0, 1.0], "bits": 1e7}]}),
    })
    return cases


def plans():
    plan = MODEL_PLAN
    cases = generic(plan, ["completion_time"])
    cases.update({
        "uavs-7": json.dumps(with_value(plan, ["uavs"], 7)),
        "uav-7": json.dumps(with_value(plan, ["uavs", 0], 7)),
        "t-5": json.dumps(with_value(plan, ["uavs", 0, "t"], 5)),
        "t-null": json.dumps(with_value(plan, ["uavs", 0, "t"], None)),
        "xy-null": json.dumps(with_value(plan, ["uavs", 0, "xy"], None)),
        "xy-1e300": json.dumps(with_value(plan, ["uavs", 1, "xy"], [[1e300, 0], [1e300, 0]])),
        "t-1e300": json.dumps(with_value(plan, ["uavs", 1, "t"], [0.0, 1e300])),
        "collect-object": json.dumps(with_value(plan, ["collect"], {})),
        "collect-5": json.dumps(with_value(plan, ["collect", 0], 5)),
        "collect-cp-text": json.dumps(with_value(plan, ["collect", 0, "cp"], "zero")),
        "collect-uav-huge": json_with(plan, ["collect", 0, "uav"], "9" * 5000),
        "completion-text": json.dumps(with_value(plan, ["completion_time"], "x")),
        "an-instance": json.dumps(INSTANCE),
    })
    return cases


def stage_plans():
    sp = STAGE_PLAN
    cases = {
        "serve-7": json.dumps(with_value(sp, ["stages", 0, "serve"], 7)),
        "serve-null": json.dumps(with_value(sp, ["stages", 0, "serve"], None)),
        "tree-5": json.dumps(with_value(sp, ["stages", 0, "tree"], 5)),
        "tree-null": json.dumps(with_value(sp, ["stages", 0, "tree"], None)),
        "serve-pair-short": json.dumps(with_value(sp, ["stages", 0, "serve"], [[0]])),
        "serve-pair-object": json.dumps(with_value(sp, ["stages", 0, "serve"], [{"uav": 0}])),
        "tree-edge-text": json.dumps(with_value(sp, ["stages", 0, "tree"], [["a", 1], [1, 2]])),
        "tree-node-huge": json_with(sp, ["stages", 0, "tree", 0, 0], "9" * 500),
        "stages-object": json.dumps(with_value(sp, ["stages"], {})),
        "stage-7": json.dumps(with_value(sp, ["stages", 0], 7)),
        "stage-xy-7": json.dumps(with_value(sp, ["stages", 0, "xy"], 7)),
        "stage-xy-1e300": json.dumps(with_value(sp, ["stages", 1, "xy"], [[1e300, 0], [0, 1e300]])),
    }
    return cases


def configs():
    cfg = CONFIG
    cases = generic(cfg, ["area_x"])
    cases.update({
        "seed-minus-3": json.dumps({**cfg, "seed": -3}),
        "seed-abc": json.dumps({**cfg, "seed": "abc"}),
        "seed-1.5": json.dumps({**cfg, "seed": 1.5}),
        "beta-0-db-1e6": json.dumps({**cfg, "beta_0_db": 1e6}),
        "noise-dbm-minus-1e6": json.dumps({**cfg, "noise_dbm": -1e6}),
        "p-u-1e300": json.dumps({**cfg, "p_u": 1e300}),
        "gamma-u2b-minus-300": json.dumps({**cfg, "gamma_u2b_db": -300}),
        "num-sns-1e8": json.dumps({**cfg, "num_sns": 100_000_000}),
        "num-sns-huge": json_with(cfg, ["num_sns"], "9" * 500),
        "area-1e300": json.dumps({**cfg, "area_x": 1e300}),
        "area-1e9": json.dumps({**cfg, "area_x": 1e9, "area_y": 1e9}),
        "kmeans-n-init-1e9": json.dumps({**cfg, "kmeans_n_init": 10**9}),
        "sns-7": json.dumps({**cfg, "sns": 7}),
        "sn-7": json.dumps({**cfg, "sns": [7]}),
        "sn-xy-null": json.dumps({**cfg, "sns": [{"xy": None, "bits": 1e7}]}),
        "unknown-field": json.dumps({**cfg, "num_sn": 40}),
        "an-instance": json.dumps(INSTANCE),
        "a-plan": json.dumps(MODEL_PLAN),
    })
    return cases


def bench_configs():
    return {
        "toml-bytes": ("toml", b'name = "\xff\xfe"\n'),
        "toml-malformed": ("toml", "name = \n[[instances]\n"),
        "toml-deep": ("toml", "a = " + "[" * 100_000 + "]" * 100_000 + "\n"),
        "toml-deepish": ("toml", "a = " + "[" * 150 + "]" * 150 + "\n"),
        "toml-int-500-digits": ("toml", BENCH.replace("time_limit = 10", "time_limit = " + "9" * 500)),
        "toml-int-5000-digits": ("toml", BENCH.replace("time_limit = 10", "time_limit = " + "9" * 5000)),
        "toml-instances-7": ("toml", 'name = "x"\ninstances = 7\n'),
        "toml-k-text": ("toml", BENCH.replace("K = [2]", 'K = ["two"]')),
        "toml-k-zero": ("toml", BENCH.replace("K = [2]", "K = [0]")),
        "toml-m-100000": ("toml", BENCH.replace("M = [1]", "M = [100000]")),
        "toml-empty": ("toml", ""),
        "yaml-bytes": ("yaml", b"name: \xff\xfe\n"),
        "yaml-malformed": ("yaml", "name: [unclosed\n  - x: : :\n"),
        # PyYAML's parser takes seconds to reach 100,000 levels; 20,000 is as far beyond the recursion limit
        "yaml-deep": ("yaml", "a: " + "[" * 20_000 + "]" * 20_000 + "\n"),
        "yaml-int-5000-digits": ("yaml", BENCH_YAML.replace("time_limit: 10", "time_limit: " + "9" * 5000)),
        "yaml-list": ("yaml", "- 1\n- 2\n"),
    }
