"""Writing output files so that a failed write never leaves a file behind.

Every writer of the project goes through :func:`write_outputs`: each file is
written to a temporary file in its target's folder (so that the rename stays on
one file system), flushed to disk, and renamed onto the target with
``os.replace``; a failure removes the temporary file and any folder the call
created, and raises :class:`~seamless.errors.OutputError` naming the option and
the path. A reader therefore sees either the old file or the complete new one.

A command with several outputs (a plan and its stage plan, the three files of
``seamless scenario``) passes them all in one call: all are staged before any is
renamed, so a target that cannot be written leaves every target as it was. Only
a rename failing after an earlier one succeeded (which on one file system takes
a file system error) could leave a partial set; the error then says which files
were replaced.

:func:`check_output` makes the same checks without writing, for commands that
want to refuse a bad ``--out`` before a long computation.
"""

from __future__ import annotations

import os
import secrets
import stat
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO, Union

from seamless.errors import OutputError

__all__ = ["Content", "check_output", "check_outputs", "write_output", "write_outputs"]

#: What a file is made of: text (written as UTF-8), bytes, or a function that
#: writes into an open binary file.
Content = Union[str, bytes, Callable[[BinaryIO], None]]


def _reason(exc: OSError) -> str:
    return f"cannot write: {exc.strerror or exc}"


def _target(path: str | Path, flag: str | None) -> Path:
    """The file a write to ``path`` replaces: symlinks followed, only a regular file or nothing."""
    p = Path(path)
    if str(p) == "" or p.name in ("", ".", ".."):
        raise OutputError(flag, p, "expected a file name")
    if p.is_symlink():
        p = Path(os.path.realpath(p))
    try:
        st = p.stat()
    except FileNotFoundError:
        return p
    except OSError as exc:  # e.g. a parent that is a file: ENOTDIR
        raise OutputError(flag, path, _reason(exc)) from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(flag, path, "is a directory; expected a file name")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(flag, path, "is not a regular file (a device, a pipe or a socket); "
                                      "outputs are written beside the target and renamed onto it")
    return p


def _missing(folder: Path) -> list[Path]:
    """``folder`` and its parents that do not exist, innermost first."""
    out = []
    while not folder.exists() and folder != folder.parent:
        out.append(folder)
        folder = folder.parent
    return out


def check_output(path: str | Path, flag: str | None = None) -> Path:
    """Refuse an output that cannot be written, without writing anything.

    The target must be a regular file or absent, and its folder an existing
    writable folder or one that can be created. Returns the target (symlinks
    followed).
    """
    p = _target(path, flag)
    missing = _missing(p.parent)
    base = missing[-1].parent if missing else p.parent
    if not base.is_dir():
        raise OutputError(flag, path, f"cannot write: {base} is not a directory")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputError(flag, path, f"cannot write: no permission to write in {base}")
    return p


def _distinct(items: Iterable[tuple[str | Path | None, str | None]]) -> list[tuple[Path, Path, str | None]]:
    """``(target, path, flag)`` of every item with a path; two items naming one file are an error."""
    seen: dict[Path, str | None] = {}
    out = []
    for p, flag in items:
        if p is None:
            continue
        t = _target(p, flag)
        key = Path(os.path.abspath(t))
        if key in seen:
            raise OutputError(flag, p, f"is written twice (also as {seen[key] or 'another output'})")
        seen[key] = flag
        out.append((t, Path(p), flag))
    return out


def check_outputs(items: Iterable[tuple[str | Path | None, str | None]]) -> None:
    """:func:`check_output` for every ``(path, flag)`` (``None`` paths skipped), and no file named twice."""
    for _, p, flag in _distinct(items):
        check_output(p, flag)


def _make_parents(folder: Path, flag: str | None, path: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; returns those created, outermost first."""
    made = []
    try:
        for d in reversed(_missing(folder)):
            d.mkdir()
            made.append(d)
    except OSError as exc:
        _remove_dirs(made)
        raise OutputError(flag, path, _reason(exc)) from None
    return made


def _remove_dirs(dirs: list[Path]) -> None:
    for d in reversed(dirs):
        try:
            d.rmdir()
        except OSError:
            pass


def _stage(target: Path, content: Content, flag: str | None, path: Path) -> Path:
    """Write ``content`` to a new temporary file beside ``target``; returns its path."""
    tmp = target.parent / f".{target.name[:80]}.{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise OutputError(flag, path, _reason(exc)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            if callable(content):
                content(f)
            else:
                f.write(content.encode("utf-8") if isinstance(content, str) else content)
            f.flush()
            os.fsync(f.fileno())
        if target.exists():  # keep the permissions of the file it replaces
            os.chmod(tmp, stat.S_IMODE(target.stat().st_mode))
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(flag, path, _reason(exc)) from None
        raise
    return tmp


def write_outputs(items: Iterable[tuple[str | Path | None, Content, str | None]]) -> None:
    """Write several files, all or none.

    Parameters
    ----------
    items
        ``(path, content, flag)`` for every file; an item whose path is
        ``None`` is skipped (an option not given). ``flag`` names the option in
        the error (``"--out"``), or ``None``.

    Raises
    ------
    OutputError
        When a target cannot be written, or two items name the same file; no
        target has then been touched (see the module docstring for the one
        exception).
    """
    given = [item for item in items if item[0] is not None]
    found = _distinct((p, flag) for p, _, flag in given)
    targets = [(t, content, flag, p) for (t, p, flag), (_, content, _) in zip(found, given)]
    made: list[Path] = []
    staged: list[tuple[Path, Path, str | None, Path]] = []
    renamed: list[Path] = []
    try:
        for t, content, flag, p in targets:
            made += _make_parents(t.parent, flag, p)
            staged.append((_stage(t, content, flag, p), t, flag, p))
        for tmp, t, flag, p in staged:
            try:
                os.replace(tmp, t)
            except OSError as exc:
                done = f" ({', '.join(map(str, renamed))} already replaced)" if renamed else ""
                raise OutputError(flag, p, _reason(exc) + done) from None
            renamed.append(t)
    except BaseException:
        for tmp, *_ in staged:
            tmp.unlink(missing_ok=True)
        if not renamed:
            _remove_dirs(made)
        raise


def write_output(path: str | Path, content: Content, flag: str | None = None) -> None:
    """Write one file atomically (:func:`write_outputs` with one item)."""
    write_outputs([(path, content, flag)])
