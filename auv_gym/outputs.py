"""Outputs that are never lost or torn: staged folders and atomic files.

A command that writes a folder of results (``paper --out``, ``bench estimators --out``,
``train --out``) writes it into a fresh staging folder beside the destination and switches
it in only when everything is written, so a reader never sees a mix of an old and a new run,
and a crash, a Ctrl-C or a full disk leaves the previous results as they were::

    with staged_dir("results/paper") as stage:      # stage: results/.paper.<random>.partial
        (stage / "report.md").write_text(...)
    # now results/paper holds exactly the new files (and the manifest)

The switch renames the old folder aside, renames the staging folder into place and removes
the old one. Between the two renames (microseconds) the destination does not exist; a
process killed exactly then leaves both folders, named, beside it (``.NAME.*.old`` and
``.NAME.*.partial``), never a mix.

A folder is only replaced if it is empty or was written by auv_gym (it holds the manifest
:data:`MANIFEST`): pointing ``--out`` at a folder of one's own files is refused, not
wiped. Single files are written with :func:`atomic_write` (a unique temporary name in the
same folder, ``fsync``, ``os.replace``), so two processes writing the same destination
never write into the same temporary file and the last complete file wins.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: File written into every staged folder: what wrote it, when, and which files it holds.
MANIFEST = ".auv_gym-output.json"


class OutputError(Exception):
    """The destination cannot be written (the message says why and names the path)."""


def check_replaceable(final: str | os.PathLike[str]) -> Path:
    """The destination folder as a Path, if auv_gym may write (or replace) it.

    Raises:
        OutputError: it exists and is not a folder; or it is a non-empty folder that
            auv_gym did not write (no :data:`MANIFEST`); or its parent is not writable.
    """
    path = Path(final)
    if str(final) == "":
        raise OutputError("empty output path")
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"{str(path)!r} exists and is not a folder")
        if any(path.iterdir()) and not (path / MANIFEST).is_file():
            raise OutputError(f"{str(path)!r} is a non-empty folder not written by auv-gym "
                              "(no manifest); choose a new or empty folder")
    existing = path.absolute().parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"cannot create {str(path)!r}: {str(existing)!r} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {str(path)!r}: folder {str(existing)!r} is not writable")
    return path


@contextlib.contextmanager
def staged_dir(final: str | os.PathLike[str], *,
               info: dict[str, Any] | None = None) -> Iterator[Path]:
    """Stage a whole output folder and switch it in on success (module docstring).

    Args:
        final: the destination folder.
        info: extra JSON-serializable facts for the manifest (e.g. the command).

    Yields:
        The staging folder (empty); write every output file into it.

    Raises:
        OutputError: before anything runs, if the destination may not be written
            (:func:`check_replaceable`) or the staging folder cannot be created.
    """
    final = check_replaceable(final)
    parent = final.absolute().parent
    stage: Path | None = None
    try:  # from before the folder's creation on, so a Ctrl-C at any point removes it
        try:
            parent.mkdir(parents=True, exist_ok=True)
            # The name is known before the folder exists (tempfile.mkdtemp names it only on
            # return: a Ctrl-C just after its mkdir left a folder this code never knew of).
            for _ in range(tempfile.TMP_MAX):  # as many tries as mkdtemp makes
                stage = parent / f".{final.name}.{secrets.token_hex(4)}.partial"
                try:
                    stage.mkdir()  # mode 0o777 less the umask: an ordinary results folder
                    break
                except FileExistsError:  # another process's: not ours to remove
                    stage = None
            if stage is None:
                raise FileExistsError(errno.EEXIST, "no unused staging folder name")
        except OSError as err:
            raise OutputError(f"cannot create a folder beside {str(final)!r}: "
                              f"{err.strerror or err}") from None
        yield stage
        files = sorted(str(p.relative_to(stage)) for p in stage.rglob("*") if p.is_file())
        manifest = {"written_by": "auv_gym", "finished_utc": time.strftime(
            "%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "files": files, **(info or {})}
        atomic_write(stage / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        _switch_in(stage, final.absolute())
    except BaseException:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _switch_in(stage: Path, final: Path) -> None:
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=final.parent))
        os.rmdir(old)
        os.rename(final, old)
    os.rename(stage, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def temporary_path(final: str | os.PathLike[str], suffix: str = ".partial") -> Path:
    """A unique, not yet existing name beside ``final`` (``.<name>.<random><suffix>``)."""
    final = Path(final)
    fd, name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=suffix,
                                dir=final.absolute().parent)
    os.close(fd)
    os.unlink(name)
    return Path(name)


def atomic_write(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a unique temporary file and ``os.replace``.

    A reader sees the old file or the whole new one, never a prefix; two writers never
    share a temporary file. On a write error (disk full) the temporary file is removed
    and the error re-raised; the destination is untouched.
    """
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else bytes(data)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.absolute().parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; keep ordinary permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


__all__ = ["MANIFEST", "OutputError", "atomic_write", "check_replaceable", "staged_dir",
           "temporary_path"]
