"""Atomic output files (seamless.outputs): a failed write leaves nothing behind."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

import pytest

from seamless.errors import InputError, OutputError
from seamless.outputs import check_output, write_output, write_outputs


def files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_writes_text_bytes_and_writers_creating_folders(tmp_path):
    write_outputs([
        (tmp_path / "a" / "b" / "x.json", "{}\n", "--out"),
        (tmp_path / "y.bin", b"\x00\x01", None),
        (tmp_path / "z.txt", lambda f: f.write(b"written"), "--z"),
        (None, "skipped: an option not given", "--none"),
    ])
    assert (tmp_path / "a" / "b" / "x.json").read_text() == "{}\n"
    assert (tmp_path / "y.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "z.txt").read_text() == "written"
    assert files(tmp_path) == ["a", "a/b", "a/b/x.json", "y.bin", "z.txt"]  # no temporary file left


def test_a_write_failing_partway_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text("the old plan")

    def half_then_full_disk(f):
        f.write(b'{"uavs": [')
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError, match=r"--out = '.*plan\.json': cannot write: No space left on device"):
        write_output(target, half_then_full_disk, "--out")
    assert target.read_text() == "the old plan"
    assert files(tmp_path) == ["plan.json"]


def test_any_error_of_a_writer_removes_the_temporary_and_the_folders_made(tmp_path):
    def broken(f):
        raise ValueError("the figure cannot be drawn")

    with pytest.raises(ValueError, match="cannot be drawn"):
        write_output(tmp_path / "new" / "deeper" / "x.png", broken)
    assert files(tmp_path) == []


def test_several_outputs_are_all_written_or_none(tmp_path):
    (tmp_path / "afile").write_text("a file")
    (tmp_path / "plan.json").write_text("old")
    with pytest.raises(OutputError, match=r"--stage-out = '.*afile/s\.json': cannot write"):
        write_outputs([(tmp_path / "plan.json", "new", "--out"), (tmp_path / "fresh.json", "new", "--extra"),
                       (tmp_path / "afile" / "s.json", "new", "--stage-out")])
    assert (tmp_path / "plan.json").read_text() == "old"
    assert files(tmp_path) == ["afile", "plan.json"]


@pytest.mark.parametrize("where", ["a-folder", "dev-full", "under-a-file", "empty-name"])
def test_unwritable_targets_are_refused_by_name(tmp_path, where):
    (tmp_path / "afile").write_text("a file")
    (tmp_path / "a-folder").mkdir()
    path, reason = {
        "a-folder": (tmp_path / "a-folder", "is a directory"),
        "dev-full": (Path("/dev/full"), "is not a regular file"),
        "under-a-file": (tmp_path / "afile" / "x.json", "Not a directory"),
        "empty-name": (Path(""), "expected a file name"),
    }[where]
    for attempt in (lambda: check_output(path, "--out"), lambda: write_output(path, "x", "--out")):
        with pytest.raises(OutputError, match=reason) as info:
            attempt()
        assert isinstance(info.value, InputError) and info.value.field == "--out"
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # never replaced, even by root
    assert files(tmp_path) == ["a-folder", "afile"]


def test_the_same_file_twice_is_refused(tmp_path):
    with pytest.raises(OutputError, match=r"--stage-out = .*is written twice \(also as --out\)"):
        write_outputs([(tmp_path / "p.json", "a", "--out"), (tmp_path / "." / "p.json", "b", "--stage-out")])
    assert files(tmp_path) == []


def test_a_link_is_written_through_and_permissions_are_kept(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old")
    real.chmod(0o640)
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_output(link, "new")
    assert link.is_symlink() and real.read_text() == "new"
    assert stat.S_IMODE(real.stat().st_mode) == 0o640


def test_check_output_accepts_what_can_be_written(tmp_path):
    assert check_output(tmp_path / "new" / "x.json") == tmp_path / "new" / "x.json"
    assert files(tmp_path) == []  # it writes nothing


def test_every_writer_of_the_package_is_atomic(tmp_path):
    """save_instance, save_plan, save_scenario and the figures refuse in one OutputError, leaving nothing."""
    import matplotlib.pyplot as plt

    from seamless.generate import generate_instance
    from seamless.instance import save_instance
    from seamless.plan import save_plan
    from seamless.plotting import save
    from seamless.scenario import generate_scenario, save_scenario
    from tests.test_plan import INSTANCE, MODEL_PLAN
    from seamless.plan import plan_from_dict

    (tmp_path / "afile").write_text("")
    bad = tmp_path / "afile" / "x"
    writers = [
        lambda: save_instance(generate_instance(2, 1, 0), bad, "--out"),
        lambda: save_plan(plan_from_dict(MODEL_PLAN, INSTANCE), bad, "--out"),
        lambda: save_scenario(generate_scenario(seed=0), bad, "--out"),
        lambda: save(plt.figure().add_subplot(), bad, "--out"),
    ]
    for w in writers:
        with pytest.raises(OutputError, match="--out = .*: cannot write: Not a directory"):
            w()
    assert files(tmp_path) == ["afile"]
