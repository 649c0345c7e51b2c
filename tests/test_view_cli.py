"""``auv-gym view``: offline replay of recordings. No test ever launches a viewer."""

from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np
import pytest

from auv_gym import cli
from auv_gym import rerun_log as rl
from auv_gym.commands import view


@pytest.fixture
def run_view(monkeypatch, capsys):
    """Run ``auv-gym view ARGS`` through cli.main; the viewer launcher records its command."""
    launched: list[list[str]] = []

    def fake_launch(cmd):
        launched.append(list(cmd))
        return 0

    monkeypatch.setattr(view, "launch", fake_launch)
    # Only this command's module: the others are not needed to parse `view`.
    monkeypatch.setattr(cli, "COMMANDS", ("view",))

    def run(*args: str):
        rc = cli.main(["view", *map(str, args)])
        out, err = capsys.readouterr()
        return rc, out, err, launched

    return run


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "ep.rrd"
    with rl.Recording(path, blueprint="episode") as rec:
        rl.log_episode(rec, np.arange(5) * 0.1, np.zeros((5, 6)), rewards=np.ones(4))
    return path


def test_view_is_a_registered_command():
    assert "view" in cli.COMMANDS


def test_missing_file_exits_2_naming_it(run_view, recording, tmp_path):
    missing = tmp_path / "nope.rrd"
    rc, _, err, launched = run_view(recording, missing)
    assert rc == 2 and str(missing) in err and err.count("\n") == 1
    assert launched == []


def test_a_file_that_is_not_a_recording_exits_2(run_view, tmp_path):
    junk = tmp_path / "junk.rrd"
    junk.write_text("hello")
    rc, _, err, launched = run_view(junk)
    assert rc == 2 and "junk.rrd" in err and launched == []


def test_bad_port_exits_2(run_view, recording):
    rc, _, err, _ = run_view("--web", "--port", "x", recording)
    assert rc == 2 and "--port" in err


def test_without_display_prints_the_command_and_launches_nothing(run_view, recording,
                                                                  monkeypatch):
    monkeypatch.setattr(view.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, out, err, launched = run_view(recording)
    assert rc == 0 and launched == []
    assert "no display" in err and rl.RERUN_VERSION in err
    assert shlex.split(out.strip()) == ["rerun", str(recording.resolve())]


def test_with_display_launches_the_bundled_viewer(run_view, recording, monkeypatch):
    monkeypatch.setattr(view.sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":0")
    rc, _, _, launched = run_view(recording, recording)
    assert rc == 0
    (cmd,) = launched
    assert Path(cmd[0]) == rl.rerun_executable() and Path(cmd[0]).is_file()
    assert cmd[1:] == [str(recording.resolve())] * 2


def test_print_only_and_web(run_view, recording, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    rc, out, _, launched = run_view("--print-only", recording)
    assert rc == 0 and launched == []
    assert shlex.split(out.strip())[1:] == [str(recording.resolve())]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, _, _, launched = run_view("--web", "--port", "9123", recording)
    assert rc == 0
    assert launched[0][1:] == ["--web-viewer", "--web-viewer-port", "9123",
                               str(recording.resolve())]


def test_a_partial_recording_is_recovered_before_viewing(run_view, tmp_path, monkeypatch):
    path = tmp_path / "cut.rrd"
    with rl.Recording(path) as rec:
        for k in range(4):
            rl.log_scalars(rec, "train/x", np.arange(10 * k, 10 * k + 10), np.ones(10))
            rec.flush()
    data = path.read_bytes()
    partial = tmp_path / "cut.rrd.partial"
    partial.write_bytes(data[: len(data) // 2 + 3])  # what a killed writer could leave
    monkeypatch.setenv("DISPLAY", ":0")
    rc, _, err, launched = run_view(partial)
    assert rc == 0 and "incomplete recording" in err
    recovered = tmp_path / "cut.recovered.rrd"
    assert launched[0][1:] == [str(recovered.resolve())]
    ok, msg = rl.verify(recovered)
    assert ok, msg
    assert rl.RecordingReader(recovered).num_rows("train/x") > 0
