"""Hostile input for every subcommand (issue 11).

Every case must end in one line on standard error and exit status 2, with no
traceback, no warning and no output file left behind. A fixed corpus covers
every input of every subcommand (malformed JSON, TOML and YAML, bytes that are
not UTF-8, integers of 500 and 5000 digits, nesting 100,000 deep, wrong shapes,
sizes far beyond the supported ones, a file of one kind given as another,
outputs that cannot be written); hypothesis then puts bad values anywhere in
valid files and options; a few cases go through the real ``seamless`` entry
point in a subprocess.

The commands run in-process (``seamless.cli.main``) in an empty working folder,
under an alarm so that a hang fails the case instead of the run.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from seamless.cli import main
from tests.fuzz_corpus import (
    CONFIG, INSTANCE, STAGE_PLAN, bench_configs, configs, files, instances, json_with, plans, stage_plans,
)
from tests.test_plan import MODEL_PLAN

ROOT = Path(__file__).resolve().parents[1]
HANG_S = 10  # a case still running after this long hangs
HIDDEN = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)  # not shown to users


@pytest.fixture(scope="module")
def f(tmp_path_factory) -> SimpleNamespace:
    return files(tmp_path_factory.mktemp("inputs"))


# -- running a case ----------------------------------------------------------------------------
class _Hang(BaseException):  # not an Exception: code that catches those must not swallow it
    pass


@dataclass
class Result:
    code: object
    out: str
    err: str

    def lines(self) -> list[str]:
        return [line for line in self.err.strip().splitlines() if line.strip()]


def run(argv: list[str], capsys) -> Result:
    """``seamless ARGV`` in-process: exit status (or "hang"/"traceback"), stdout, stderr (warnings included)."""

    def alarm(*_):
        raise _Hang()

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG_S, 1.0)  # and again every second, should it be swallowed
    extra = ""
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            try:
                code = main([str(a) for a in argv])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) or exc.code is None else 1
                if isinstance(exc.code, str):
                    extra += exc.code + "\n"
            except _Hang:
                code = "hang"
                extra += f"still running after {HANG_S} s\n"
            except Exception:  # noqa: BLE001 - what a user would see as a traceback
                code = "traceback"
                extra += traceback.format_exc()
        for w in caught:
            if not issubclass(w.category, HIDDEN):
                extra += f"{w.filename}:{w.lineno}: {w.category.__name__}: {w.message}\n"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    return Result(code, out, err + extra)


def tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def assert_refused(res: Result, argv, before: list[str] | None = None, work: Path | None = None) -> None:
    where = f"seamless {' '.join(map(str, argv))[:300]}"
    assert "Traceback" not in res.err, f"{where}: traceback\n{res.err[-3000:]}"
    assert res.code == 2, f"{where}: exit {res.code}, expected 2\nstderr: {res.err[-2000:]}"
    assert len(res.lines()) == 1, f"{where}: {len(res.lines())} lines on stderr, expected 1\n{res.err[-2000:]}"
    if work is not None:
        assert tree(work) == before, f"{where}: left behind {sorted(set(tree(work)) - set(before))}"
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode), "/dev/full was replaced"


@pytest.fixture()
def work(tmp_path, monkeypatch) -> Path:
    """An empty working folder (default outputs such as out/... land here)."""
    w = tmp_path / "work"
    w.mkdir()
    monkeypatch.chdir(w)
    return w


def refused(argv, capsys, work: Path) -> None:
    before = tree(work)
    assert_refused(run(argv, capsys), argv, before, work)


# -- the fixed corpus ------------------------------------------------------------------------------
def _write(folder: Path, name: str, content) -> Path:
    p = folder / name
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    return p


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    base = tmp_path_factory.mktemp("corpus")
    out = {}
    for kind, cases, suffix in (("instance", instances(), "json"), ("plan", plans(), "json"),
                                ("stage", stage_plans(), "json"), ("config", configs(), "json")):
        for name, content in cases.items():
            out[kind, name] = _write(base, f"{kind}-{name}.{suffix}", content)
    for name, (suffix, content) in bench_configs().items():
        out["bench", name] = _write(base, f"{name}.{suffix}", content)
    return out


def _ids(cases):
    return sorted(cases)


# every command that reads an instance, with the rest of its arguments valid
INSTANCE_COMMANDS = {
    "verify": lambda i, f: ["verify", i, f.plan_json],
    "plot": lambda i, f: ["plot", i, "--out", "x.png"],
    "plan": lambda i, f: ["plan", i, "--method", "pmtp", "--out", "p.json"],
    "bound": lambda i, f: ["bound", i],
    "solve": lambda i, f: ["solve", i, "--time-limit", "5", "--no-refine", "--out", "s.json"],
}


@pytest.mark.parametrize("command", sorted(INSTANCE_COMMANDS))
@pytest.mark.parametrize("case", _ids(instances()))
def test_bad_instance(case, command, corpus, f, capsys, work):
    refused(INSTANCE_COMMANDS[command](corpus["instance", case], f), capsys, work)


@pytest.mark.parametrize("command", ["verify", "plot"])
@pytest.mark.parametrize("case", _ids(plans()) + [f"stage:{c}" for c in _ids(stage_plans())])
def test_bad_plan(case, command, corpus, f, capsys, work):
    p = corpus[("stage", case[6:]) if case.startswith("stage:") else ("plan", case)]
    argv = ["verify", f.instance_json, p] if command == "verify" else ["plot", f.instance_json, p, "--out", "x.png"]
    refused(argv, capsys, work)


@pytest.mark.parametrize("case", _ids(stage_plans()) + ["timed-plan", "deep", "bytes"])
def test_bad_warm_start(case, corpus, f, capsys, work):
    p = {"timed-plan": f.plan_json, "deep": corpus["plan", "deep"], "bytes": corpus["plan", "bytes"]}.get(case)
    p = p or corpus["stage", case]
    refused(["solve", f.instance_json, "--warm-start", p, "--time-limit", "5", "--no-refine"], capsys, work)


@pytest.mark.parametrize("case", _ids(configs()))
def test_bad_scenario_config(case, corpus, capsys, work):
    refused(["scenario", "--config", corpus["config", case], "--out", "sc"], capsys, work)


@pytest.mark.parametrize("case", _ids(configs()) + ["an-instance-file"])
def test_bad_plot_scenario(case, corpus, f, capsys, work):
    sc = f.instance_json if case == "an-instance-file" else corpus["config", case]
    refused(["plot", f.instance_json, "--scenario", sc, "--out", "x.png"], capsys, work)


@pytest.mark.parametrize("case", _ids(bench_configs()))
def test_bad_bench_config(case, corpus, capsys, work):
    refused(["bench", corpus["bench", case], "--out", "b", "--no-progress"], capsys, work)


@pytest.mark.parametrize("what", ["missing", "folder"])
@pytest.mark.parametrize("command", sorted(INSTANCE_COMMANDS))
def test_missing_or_folder_instance(what, command, f, capsys, work):
    i = {"missing": f.missing, "folder": f.folder}[what]
    refused(INSTANCE_COMMANDS[command](i, f), capsys, work)


OPTION_CASES = {
    # scenario
    "scenario --seed -1": lambda f: ["scenario", "--config", f.config_json, "--seed", "-1", "--out", "sc"],
    "scenario --num-sns 0": lambda f: ["scenario", "--num-sns", "0", "--out", "sc"],
    "scenario --num-sns 100000000": lambda f: ["scenario", "--num-sns", "100000000", "--out", "sc"],
    "scenario --num-sns with sns": lambda f: ["scenario", "--config", f.scenario, "--num-sns", "5", "--out", "sc"],
    "scenario --config missing": lambda f: ["scenario", "--config", f.missing, "--out", "sc"],
    "scenario --config folder": lambda f: ["scenario", "--config", f.folder, "--out", "sc"],
    # plot
    "plot --times nan": lambda f: ["plot", f.instance_json, f.plan_json, "--out", "x.png", "--times", "nan"],
    "plot --times inf": lambda f: ["plot", f.instance_json, f.plan_json, "--out", "x.png", "--times", "inf"],
    "plot --times -5": lambda f: ["plot", f.instance_json, f.plan_json, "--out", "x.png", "--times", "-5"],
    "plot --times beyond T": lambda f: ["plot", f.instance_json, f.plan_json, "--out", "x.png", "--times", "1e9"],
    "plot --times without a plan": lambda f: ["plot", f.instance_json, "--out", "x.png", "--times", "1"],
    "plot --out not png": lambda f: ["plot", f.instance_json, "--out", "x.txt"],
    # bound, solve
    "bound --time-limit nan": lambda f: ["bound", f.instance_json, "--time-limit", "nan"],
    "bound --time-limit -1": lambda f: ["bound", f.instance_json, "--time-limit", "-1"],
    "solve --time-limit nan": lambda f: ["solve", f.instance_json, "--time-limit", "nan", "--no-refine"],
    "solve --dt 1e-6": lambda f: ["solve", f.instance_json, "--formulation", "time-milp", "--dt", "1e-6"],
    "solve --dt nan": lambda f: ["solve", f.instance_json, "--formulation", "time-milp", "--dt", "nan"],
    "solve --polygon 0": lambda f: ["solve", f.instance_json, "--polygon", "0", "--no-refine"],
    # plan
    "plan ttp --stage-out": lambda f: ["plan", f.instance_json, "--method", "ttp", "--out", "p.json",
                                       "--stage-out", "s.json"],
    "plan --out = --stage-out": lambda f: ["plan", f.instance_json, "--method", "pmtp", "--out", "p.json",
                                           "--stage-out", "p.json"],
    # bench, bench-report
    "bench --workers 0": lambda f: ["bench", f.bench_toml, "--workers", "0", "--out", "b"],
    "bench --scheduler nowhere": lambda f: ["bench", f.bench_toml, "--scheduler", "tcp://127.0.0.1:9",
                                            "--out", "b", "--no-progress"],
    "bench config missing": lambda f: ["bench", f.missing, "--out", "b"],
    "bench config folder": lambda f: ["bench", f.folder, "--out", "b"],
    "bench-report missing": lambda f: ["bench-report", f.missing],
    "bench-report without run.json": lambda f: ["bench-report", f.run_none],
    "bench-report run.json bytes": lambda f: ["bench-report", f.run_bytes],
    "bench-report run.json malformed": lambda f: ["bench-report", f.run_malformed],
    "bench-report run.json deep": lambda f: ["bench-report", f.run_deep],
    "bench-report run.json a list": lambda f: ["bench-report", f.run_shape],
    # generate
    "generate --k 0": lambda f: ["generate", "--k", "0", "--m", "2"],
    "generate --k -1": lambda f: ["generate", "--k", "-1", "--m", "2"],
    "generate --k abc": lambda f: ["generate", "--k", "abc", "--m", "2"],
    "generate --k 10000000": lambda f: ["generate", "--k", "10000000", "--m", "2"],
    "generate --k huge": lambda f: ["generate", "--k", "9" * 500, "--m", "2"],
    "generate --m 0": lambda f: ["generate", "--k", "3", "--m", "0"],
    "generate --m 100000": lambda f: ["generate", "--k", "3", "--m", "100000"],
    "generate --m huge": lambda f: ["generate", "--k", "3", "--m", "9" * 500],
    "generate --seed -1": lambda f: ["generate", "--k", "3", "--m", "2", "--seed", "-1"],
    "generate --fill 0": lambda f: ["generate", "--k", "3", "--m", "2", "--fill", "0"],
    "generate --fill nan": lambda f: ["generate", "--k", "3", "--m", "2", "--fill", "nan"],
    "generate --hover 5 1": lambda f: ["generate", "--k", "3", "--m", "2", "--hover", "5", "1"],
    "generate --hover nan 1": lambda f: ["generate", "--k", "3", "--m", "2", "--hover", "nan", "1"],
    "generate --hover 0 1e300": lambda f: ["generate", "--k", "3", "--m", "2", "--hover", "0", "1e300"],
    "generate --r-u2u 1e300": lambda f: ["generate", "--k", "3", "--m", "2", "--r-u2u", "1e300"],
    "generate --r-u2b -1": lambda f: ["generate", "--k", "3", "--m", "2", "--r-u2b", "-1"],
    "generate --r-u2b inf": lambda f: ["generate", "--k", "3", "--m", "2", "--r-u2b", "inf"],
    "generate --v-max 0": lambda f: ["generate", "--k", "3", "--m", "2", "--v-max", "0"],
    "generate --d-safe inf": lambda f: ["generate", "--k", "3", "--m", "2", "--d-safe", "inf"],
    # reproduce
    "reproduce --seeds abc": lambda f: ["reproduce", "--seeds", "abc"],
    "reproduce --seeds 0": lambda f: ["reproduce", "--seeds", "0"],
    "reproduce --experiments zzz": lambda f: ["reproduce", "--experiments", "zzz"],
    "reproduce --workers 0": lambda f: ["reproduce", "--workers", "0"],
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_bad_option(case, f, capsys, work):
    refused(OPTION_CASES[case](f), capsys, work)


# -- outputs that cannot be written ---------------------------------------------------------------
# Each command with its outputs: the argv given one unwritable path (a file name under a file,
# /dev/full, an existing folder) in place of OUT.
OUTPUT_COMMANDS = {
    "scenario --out": lambda f, out: ["scenario", "--config", f.config_json, "--out", out],
    "plot --out": lambda f, out: ["plot", f.instance_json, f.plan_json, "--out", out],
    "generate --out": lambda f, out: ["generate", "--k", "3", "--m", "2", "--out", out],
    "plan --out": lambda f, out: ["plan", f.instance_json, "--method", "pmtp", "--out", out],
    "plan --stage-out": lambda f, out: ["plan", f.instance_json, "--method", "pmtp", "--out", "p.json",
                                        "--stage-out", out],
    "solve --out": lambda f, out: ["solve", f.instance_json, "--time-limit", "5", "--no-refine", "--out", out],
    "solve --stage-out": lambda f, out: ["solve", f.instance_json, "--time-limit", "5", "--no-refine",
                                         "--out", "s.json", "--stage-out", out],
    "bench --out": lambda f, out: ["bench", f.bench_toml, "--out", out, "--no-progress"],
    "reproduce --out": lambda f, out: ["reproduce", "--out", out, "--seeds", "1", "--experiments", "a",
                                       "--no-figures"],
}
UNWRITABLE = {
    "under-a-file": lambda work: (work / "afile").touch() or work / "afile" / "x.png",
    "dev-full": lambda work: Path("/dev/full"),
    "a-folder": lambda work: (work / "dir.png").mkdir() or work / "dir.png",
}
FOLDER_OUTPUTS = ("scenario --out", "bench --out", "reproduce --out")  # these name a folder
SKIP_OUTPUT = {("reproduce --out", "a-folder"), ("bench --out", "a-folder")}  # a folder is what they want


@pytest.mark.parametrize("command, kind", [(c, k) for c in sorted(OUTPUT_COMMANDS) for k in sorted(UNWRITABLE)
                                           if (c, k) not in SKIP_OUTPUT])
def test_unwritable_output(command, kind, f, capsys, work):
    out = UNWRITABLE[kind](work)
    if command in FOLDER_OUTPUTS and kind == "a-folder":
        (out / "scenario.png").mkdir()  # a folder where scenario's third output goes
    refused(OUTPUT_COMMANDS[command](f, out), capsys, work)


def test_scenario_writes_all_three_files_or_none(f, capsys, work):
    out = work / "sc"
    out.mkdir()
    (out / "instance.json").write_text("old")
    (out / "scenario.png").mkdir()  # the last of the three cannot be written
    refused(["scenario", "--config", f.config_json, "--out", out], capsys, work)
    assert (out / "instance.json").read_text() == "old"


# -- hypothesis: bad values anywhere in valid files and options -----------------------------------------
def _paths(doc, prefix=()):
    """Every node path of a JSON document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


#: Raw JSON literals of values no field takes, or that are far beyond the supported sizes.
HOSTILE_LITERALS = ["9" * 400, "-" + "9" * 400, "9" * 5000, "NaN", "Infinity", "-Infinity", "1e999", "1e300",
                    "-1e300", "1e13", "100000", "-1", "0", "null", "true", '""', '"abc"', "[]", "{}", "[7]",
                    '{"a": 1}', "[[1, 2, 3]]", "[" * 120 + "]" * 120]
hostile_json = st.one_of(
    st.sampled_from(HOSTILE_LITERALS),
    st.floats(allow_nan=True, allow_infinity=True).filter(lambda x: not 1e-3 < abs(x) < 1e6).map(
        lambda x: json.dumps(x)),
    st.integers(min_value=-10, max_value=10).map(str),
    st.text(max_size=4).map(json.dumps),
)
DOCS = {"instance": INSTANCE, "plan": MODEL_PLAN, "stage": STAGE_PLAN, "config": CONFIG}


def _argv(kind: str, path: Path, f) -> list:
    return {
        "instance": ["verify", path, f.plan_json],
        "plan": ["verify", f.instance_json, path],
        "stage": ["verify", f.instance_json, path],
        "config": ["scenario", "--config", path, "--out", "sc"],
    }[kind]


def assert_contract(res: Result, argv, before, work) -> None:
    """Success (0, or 1 for an infeasible plan) or a refusal in one line; never a traceback."""
    where = f"seamless {' '.join(map(str, argv))[:300]}"
    assert "Traceback" not in res.err, f"{where}: traceback\n{res.err[-3000:]}"
    assert res.code in (0, 1, 2), f"{where}: exit {res.code}\n{res.err[-2000:]}"
    if res.code == 2:
        assert_refused(res, argv, before, work)
    else:
        assert not res.lines(), f"{where}: exit {res.code} with stderr\n{res.err[-2000:]}"


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_hostile_values_anywhere(data, f, capsys, tmp_path):
    kind = data.draw(st.sampled_from(sorted(DOCS)), label="kind")
    doc = DOCS[kind]
    path = data.draw(st.sampled_from([p for p in _paths(doc) if p]), label="path")
    literal = data.draw(hostile_json, label="value")
    text = json_with(doc, list(path), literal)
    w = Path(tempfile.mkdtemp(dir=tmp_path))
    p = w.with_suffix(".json")
    p.write_text(text)
    old = os.getcwd()
    os.chdir(w)
    try:
        argv = _argv(kind, p, f)
        assert_contract(run(argv, capsys), argv, [], w)
    finally:
        os.chdir(old)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_hostile_bytes(data, f, capsys, tmp_path):
    kind = data.draw(st.sampled_from(["instance", "plan", "config"]), label="kind")
    good = json.dumps(DOCS[kind]).encode()
    at = data.draw(st.integers(0, len(good)), label="at")
    junk = data.draw(st.binary(min_size=1, max_size=8), label="junk")
    cut = data.draw(st.booleans(), label="truncate")
    raw = good[:at] + junk + (b"" if cut else good[at:])
    w = Path(tempfile.mkdtemp(dir=tmp_path))
    p = w.with_suffix(".json")
    p.write_bytes(raw)
    argv = _argv(kind, p, f)
    old = os.getcwd()
    os.chdir(w)
    try:
        assert_contract(run(argv, capsys), argv, [], w)
    finally:
        os.chdir(old)


GENERATE_FLAGS = ["--k", "--m", "--seed", "--r-u2u", "--r-u2b", "--v-max", "--d-safe", "--fill"]
option_values = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e300", "-1e300", "9" * 400, "abc", "", "1.5", "1e13",
                     "10000000", "3"]),
    st.integers(-5, 6).map(str),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_hostile_generate_options(data, capsys, tmp_path):
    chosen = data.draw(st.dictionaries(st.sampled_from(GENERATE_FLAGS), option_values, min_size=1, max_size=3))
    argv = ["generate"] + [x for k, v in {"--k": "3", "--m": "2", **chosen}.items() for x in (k, v)]
    w = Path(tempfile.mkdtemp(dir=tmp_path))
    old = os.getcwd()
    os.chdir(w)
    try:
        res = run(argv, capsys)
        assert_contract(res, argv, [], w)
        if res.code == 0:  # it wrote exactly the one instance it names, and it reads back
            from seamless.instance import load_instance

            (written,) = tree(w / "out")
            assert load_instance(w / "out" / written).num_cps == int(float(dict(zip(argv[1::2], argv[2::2]))["--k"]))
    finally:
        os.chdir(old)


# -- through the real entry point --------------------------------------------------------------------
def _entry_point() -> list[str]:
    script = Path(sys.executable).with_name("seamless")
    if not script.exists():
        found = shutil.which("seamless")
        if found is None:
            pytest.skip("no seamless entry point installed")
        script = Path(found)
    return [str(script)]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env["MPLBACKEND"] = "Agg"
    return env


SUBPROCESS_CASES = {
    "verify bytes": lambda f, c, w: ["verify", c["instance", "bytes"], f.plan_json],
    "verify deep": lambda f, c, w: ["verify", c["instance", "deep"], f.plan_json],
    "bound int-5000-digits": lambda f, c, w: ["bound", c["instance", "int-5000-digits"]],
    "plan a plan as instance": lambda f, c, w: ["plan", f.plan_json, "--method", "pmtp", "--out", w / "x.json"],
    "generate --out under a file": lambda f, c, w: ["generate", "--k", "2", "--m", "1", "--out",
                                                    (w / "afile").touch() or w / "afile" / "x.json"],
}


@pytest.mark.parametrize("case", sorted(SUBPROCESS_CASES))
def test_entry_point(case, f, corpus, tmp_path):
    w = tmp_path / "w"
    w.mkdir()
    argv = [str(a) for a in SUBPROCESS_CASES[case](f, corpus, w)]
    before = tree(w)
    proc = subprocess.run(_entry_point() + argv, capture_output=True, text=True, env=_env(), cwd=w, timeout=120)
    assert_refused(Result(proc.returncode, proc.stdout, proc.stderr), argv, before, w)


def test_entry_point_closed_pipe_is_quiet(f):
    """``seamless verify ... | head -1``: the reader is gone; no traceback, status 141 (128 + SIGPIPE)."""
    r, w = os.pipe()
    os.close(r)  # the reader went away before the first line
    try:
        proc = subprocess.run(_entry_point() + ["verify", str(f.instance_json), str(f.plan_json)],
                              stdout=w, stderr=subprocess.PIPE, text=True, env=_env(), timeout=120)
    finally:
        os.close(w)
    assert proc.stderr == "" and proc.returncode == 141
