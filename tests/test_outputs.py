"""auv_gym.outputs: staged folders and atomic files (no lost or torn outputs)."""

from __future__ import annotations

import json
import os

import pytest

from auv_gym.outputs import (
    MANIFEST,
    OutputError,
    atomic_write,
    check_replaceable,
    staged_dir,
    temporary_path,
)


def test_staged_dir_replaces_previous_run_whole(tmp_path):
    out = tmp_path / "res"
    with staged_dir(out, info={"command": "first"}) as st:
        (st / "a.txt").write_text("old a")
        (st / "only_old.txt").write_text("x")
    with staged_dir(out) as st:
        assert not (st / "a.txt").exists()          # a fresh, empty stage
        (st / "a.txt").write_text("new a")
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "a.txt"]
    assert (out / "a.txt").read_text() == "new a"
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["files"] == ["a.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["res"]   # no staging or old folder left


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failed_run_leaves_previous_outputs(tmp_path, exc):
    out = tmp_path / "res"
    with staged_dir(out) as st:
        (st / "a.txt").write_text("old")
    with pytest.raises(exc), staged_dir(out) as st:
        (st / "a.txt").write_text("half")
        raise exc()
    assert (out / "a.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["res"]


def test_a_ctrl_c_just_after_the_staging_folder_is_made_leaves_nothing(tmp_path, monkeypatch):
    """The Ctrl-C a watcher sends the moment the staging folder appears lands right after
    its mkdir returns: here raised from mkdir itself, once the folder exists (the sweep's
    Ctrl-C test in tests/test_ray_seam.py hits that moment at random)."""
    real = os.mkdir

    def mkdir_then_ctrl_c(path, *args, **kwargs):  # type: ignore[no-untyped-def]
        real(path, *args, **kwargs)
        if str(path).endswith(".partial"):
            raise KeyboardInterrupt

    monkeypatch.setattr(os, "mkdir", mkdir_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt), staged_dir(tmp_path / "res"):
        pass
    assert os.listdir(tmp_path) == []
    (tmp_path / "res").mkdir()  # with a previous result beside it too
    with pytest.raises(KeyboardInterrupt), staged_dir(tmp_path / "res"):
        pass
    assert os.listdir(tmp_path) == ["res"]


def test_foreign_folder_is_refused_not_wiped(tmp_path):
    (tmp_path / "mine.txt").write_text("precious")
    with pytest.raises(OutputError, match="not written by auv-gym"), staged_dir(tmp_path):
        pass
    assert (tmp_path / "mine.txt").read_text() == "precious"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_replaceable(empty) == empty


def test_destination_that_is_a_file_or_empty_is_refused(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        check_replaceable(f)
    with pytest.raises(OutputError, match="empty"):
        check_replaceable("")


def test_atomic_write_keeps_destination_on_failure(tmp_path, monkeypatch):
    dest = tmp_path / "x.json"
    atomic_write(dest, "old")

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError, match="No space"):
        atomic_write(dest, "new")
    assert dest.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_temporary_paths_are_unique(tmp_path):
    names = {temporary_path(tmp_path / "a.rrd") for _ in range(50)}
    assert len(names) == 50
    assert all(n.parent == tmp_path and n.name.endswith(".partial") for n in names)
    assert not any(n.exists() for n in names)


def test_outputs_get_ordinary_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        with staged_dir(tmp_path / "res") as st:
            (st / "a.txt").write_text("x")
        atomic_write(tmp_path / "f.txt", "y")
    finally:
        os.umask(old)
    assert (tmp_path / "res").stat().st_mode & 0o777 == 0o755
    assert (tmp_path / "res" / MANIFEST).stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o644
