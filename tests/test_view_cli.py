"""``auv-gym view``: offline replay of recordings.

No test opens a viewer window or a browser; one starts the real ``--web`` server (the
bundled rerun binary) to check where it listens.
"""

from __future__ import annotations

import os
import shlex
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from _proc import sigint_as_in_a_terminal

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


def test_without_display_says_where_to_look_launches_nothing_and_exits_1(run_view, recording,
                                                                         monkeypatch):
    monkeypatch.setattr(view.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, out, err, launched = run_view(recording)
    assert rc == 1 and launched == []
    assert err.count("\n") == 1 and "no display" in err and rl.RERUN_VERSION in err
    # the address that opens the recording, not the bare page
    assert "http://localhost:9090/?url=rerun+http://localhost:9876/proxy" in err
    assert f"auv-gym view --web {recording.resolve()}" in err
    assert shlex.split(out.strip()) == ["rerun", str(recording.resolve())]
    rc, _, err, _ = run_view("--port", "9100", "--grpc-port", "9200", recording)
    assert rc == 1 and "?url=rerun+http://localhost:9200/proxy" in err
    assert "auv-gym view --web --port 9100 --grpc-port 9200" in err


def test_with_display_launches_the_bundled_viewer(run_view, recording, monkeypatch):
    monkeypatch.setattr(view.sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":0")
    rc, _, _, launched = run_view(recording, recording)
    assert rc == 0
    (cmd,) = launched
    assert Path(cmd[0]) == rl.rerun_executable() and Path(cmd[0]).is_file()
    assert cmd[1:] == [str(recording.resolve())] * 2


def test_print_only(run_view, recording, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    rc, out, _, launched = run_view("--print-only", recording)
    assert rc == 0 and launched == []
    assert shlex.split(out.strip())[1:] == [str(recording.resolve())]


def test_web_serves_on_localhost_by_default_and_prints_the_address(run_view, recording,
                                                                   monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, _, err, launched = run_view("--web", "--port", "9123", recording)
    assert rc == 0
    assert launched[0][1:] == ["--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", "9123",
                               "--port", "9876", str(recording.resolve())]
    assert "http://localhost:9123/?url=rerun+http://localhost:9876/proxy" in err


@pytest.mark.parametrize("bind, shown", [("0.0.0.0", "localhost"), ("::", "localhost"),
                                         ("192.168.1.7", "192.168.1.7"), ("::1", "localhost"),
                                         ("fd00::5", "[fd00::5]")])
def test_web_binds_elsewhere_when_asked(run_view, recording, bind, shown):
    rc, _, err, launched = run_view("--web", "--bind", bind, "--grpc-port", "9001", recording)
    assert rc == 0
    cmd = launched[0]
    assert cmd[cmd.index("--bind") + 1] == bind and cmd[cmd.index("--port") + 1] == "9001"
    assert f"http://{shown}:9090/?url=rerun+http://{shown}:9001/proxy" in err


@pytest.mark.parametrize("args, option", [
    (("--bind", "example.org"), "--bind"), (("--bind", "300.1.1.1"), "--bind"),
    (("--grpc-port", "0"), "--grpc-port"), (("--port", "70000"), "--port"),
    (("--port", "9000", "--grpc-port", "9000"), "--grpc-port"),
])
def test_bad_web_options_exit_2_naming_them(run_view, recording, args, option):
    rc, _, err, launched = run_view("--web", *args, recording)
    assert rc == 2 and option in err and err.count("\n") == 1 and launched == []


def test_a_viewer_that_fails_exits_1_with_one_line(run_view, recording, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(view, "launch", lambda cmd: 3)
    rc, _, err, _ = run_view(recording)
    assert rc == 1 and err.count("\n") == 1 and "exited with status 3" in err
    rc, _, err, _ = run_view("--web", recording)
    assert rc == 1 and err.count("\n") == 2 and "port 9090 or 9876 in use" in err


def test_a_viewer_that_cannot_start_exits_1_with_one_line(recording, monkeypatch, capsys,
                                                          tmp_path):
    # the real launcher, on a binary that is not there: nothing starts
    monkeypatch.setattr(cli, "COMMANDS", ("view",))
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("RERUN_CLI_PATH", str(tmp_path / "no-rerun"))
    rc = cli.main(["view", str(recording)])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "cannot start the viewer" in err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_web_server_really_listens_on_localhost_only(recording, tmp_path, stop):
    """The real `auv-gym view --web` (the bundled rerun server, no browser): the page and the
    data port listen on 127.0.0.1, the page answers; Ctrl-C or SIGTERM stops it, server
    included, with status 0."""
    psutil = pytest.importorskip("psutil")
    port, grpc = _free_port(), _free_port()
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    proc = subprocess.Popen([sys.executable, "-m", "auv_gym.cli", "view", "--web", "--port",
                             str(port), "--grpc-port", str(grpc), str(recording)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True,
                            preexec_fn=sigint_as_in_a_terminal)
    try:
        deadline = time.monotonic() + 60
        listening: dict[int, str] = {}
        while time.monotonic() < deadline and len(listening) < 2:
            time.sleep(0.3)
            assert proc.poll() is None, proc.communicate()
            for c in psutil.net_connections(kind="tcp"):
                if c.status == psutil.CONN_LISTEN and c.laddr.port in (port, grpc):
                    listening[c.laddr.port] = c.laddr.ip
        assert listening == {port: "127.0.0.1", grpc: "127.0.0.1"}
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as r:
            assert r.status == 200 and b"rerun" in r.read().lower()
        server = [c for c in psutil.Process(proc.pid).children(recursive=True)]
        assert server
    finally:
        proc.send_signal(stop)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    assert proc.returncode == 0, err
    assert not any(c.is_running() and c.status() != psutil.STATUS_ZOMBIE for c in server)
    assert f"http://localhost:{port}/?url=rerun+http://localhost:{grpc}/proxy" in err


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
