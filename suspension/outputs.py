"""Writing result files safely: nothing before the input is valid, nothing half written, nothing left on failure.

* :func:`check_writable` says whether a file or directory *could* be written,
  without creating anything (commands call it while validating their input).
* :func:`atomic_write` writes one file through a temporary name and a rename.
* :func:`write_files` writes a whole batch (every file rendered beforehand) and,
  on any error or an interrupt, removes the files it wrote and the directories
  it created, so a failed or interrupted run leaves the disk as it found it.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path


class OutputError(ValueError):
    """A path that cannot be written (named with the reason)."""


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def check_writable(path: Path | str, *, directory: bool = True) -> None:
    """Raise :class:`OutputError` unless ``path`` could be written; create nothing.

    Args:
        path: A directory to write into (``directory=True``) or a file to write.
        directory: Whether ``path`` names a directory.
    """
    if str(path).strip() == "":
        raise OutputError(f"{str(path)!r}: an empty path; give a directory or file name")
    try:
        _check(Path(path).expanduser(), directory)
    except ValueError as exc:  # e.g. an embedded NUL byte
        raise OutputError(f"{str(path)!r}: not a usable path: {exc}") from None


def _check(p: Path, directory: bool) -> None:
    if p.exists():
        if directory and not p.is_dir():
            raise OutputError(f"{p} exists and is not a directory")
        if not directory and p.is_dir():
            raise OutputError(f"{p} is a directory, not a file")
        target = p if directory else p.parent
    else:
        target = _nearest_existing(p.parent if not directory else p)
        if target.exists() and not target.is_dir():
            raise OutputError(f"{p}: {target} is a file, so nothing can be created under it")
    if not os.access(target, os.W_OK | os.X_OK):
        raise OutputError(f"{p} is not writable: no write permission in {target}")
    name_max = os.pathconf(target, "PC_NAME_MAX")
    for part in p.absolute().relative_to(target.absolute()).parts:
        if len(os.fsencode(part)) > name_max:
            raise OutputError(f"{p}: the name {part[:40]!r}... is longer than {name_max} bytes")
    # Permission bits are not the whole story (root passes os.access even on /proc): ask the file system.
    try:
        fd, probe = tempfile.mkstemp(prefix=".probe.", dir=target)
    except OSError as exc:
        raise OutputError(f"{p} is not writable: {exc.strerror or exc}") from None
    os.close(fd)
    Path(probe).unlink()


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and a rename (the parent must exist)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a result file is as readable as any other
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_files(root: Path | str, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write ``files`` (relative path -> content) under ``root``, all or nothing.

    Directories are created as needed; if anything fails (or the user
    interrupts), every file written and every directory created by this call is
    removed again before the error propagates.

    Returns:
        The paths written.
    """
    root = Path(root)
    created: list[Path] = []
    written: list[Path] = []
    try:
        for rel, data in files.items():
            path = root / rel
            missing = []
            d = path.parent
            while not d.exists():
                missing.append(d)
                d = d.parent
            for d in reversed(missing):
                d.mkdir()
                created.append(d)
            existed = path.exists()
            atomic_write(path, data)
            if not existed:
                written.append(path)
    except BaseException:
        for path in written:
            path.unlink(missing_ok=True)
        for d in reversed(created):
            shutil.rmtree(d, ignore_errors=True)
        raise
    return [root / rel for rel in files]
