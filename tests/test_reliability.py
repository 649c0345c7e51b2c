"""Issue 9: requests refused before they run, runs interrupted cleanly, unstable steps.

Oracles: int64 and memory arithmetic, the exact conservation of |v|² without noise or
forces (SPEC §1), and the process's own exit status and files after a real SIGINT.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from _proc import sigint_as_in_a_terminal

from auv_gym import cli, integrators
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, drift
from auv_gym.integrators import (
    NumericalWarning,
    TooLargeError,
    UnstableStepError,
    propagate,
    sample_paths,
    simulate,
    stream_states,
)
from auv_gym.noise import NOISE_FREE, PAPER_LOW

TAU0 = np.zeros(6)
EXE = Path(sys.executable).parent / "auv-gym"


def _run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


# --- step counts that overflow or round to nothing ------------------------------------
@pytest.mark.parametrize("extra", [["--times", "0,1e20"], ["--times", "1", "--dt", "1e-300"],
                                   ["--times", "1e300", "--dt", "1e-10"]])
def test_cli_refuses_step_counts_past_int64(capsys, extra) -> None:  # type: ignore[no-untyped-def]
    rc, out, err = _run(capsys, ["simulate", "--paths", "4", *extra, "--json"])
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and "--dt" in err and "steps" in err, err


@pytest.mark.parametrize("times, dt", [([0.0, 1e20], 0.01), ([1.0], 1e-300)])
def test_api_refuses_step_counts_past_int64(times: list[float], dt: float) -> None:
    for fn in (simulate, sample_paths):
        with pytest.raises(ValueError, match=r"dt .* steps"):
            fn(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, TAU0, times, 4, dt=dt, seed=0)
    with pytest.raises(ValueError, match=r"dt .* steps"):
        propagate(np.zeros((2, 6)), TAU0, np.zeros(6), times[-1], dt, PAPER_VEHICLE,
                  np.random.default_rng(0))


# --- requests that cannot fit -----------------------------------------------------------
def test_recorded_paths_that_cannot_fit_are_refused_before_the_simulation(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        tmp_path: Path) -> None:
    def must_not_run(*a: object, **k: object) -> None:
        raise AssertionError("the simulation ran before the refusal")

    monkeypatch.setattr(integrators, "simulate", must_not_run)
    rc, out, err = _run(capsys, ["simulate", "--paths", "10", "--times", "0,1,2",
                                 "--rerun", str(tmp_path / "a.rrd"), "--rerun-paths",
                                 str(10**9)])
    assert rc == 2 and out == "" and err.count("\n") == 1
    # 201 display points x 10⁹ paths x 6 float64 = 9.65 TB: the estimate is in the line.
    assert "--rerun-paths" in err and "9.65 TB" in err, err
    assert list(tmp_path.iterdir()) == []


def test_paths_beyond_memory_or_a_day_are_refused(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    rc, out, err = _run(capsys, ["simulate", "--paths", str(10**12), "--times", "1"])
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "--paths" in err and "1e+14 path-steps" in err and "24 h" in err, err
    with pytest.raises(TooLargeError, match="n_paths: the run would need"):
        sample_paths(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, TAU0, np.linspace(0, 1, 1000),
                     10**9, seed=0)
    monkeypatch.setattr(integrators, "available_memory", lambda: 1000)
    rc, out, err = _run(capsys, ["simulate", "--paths", "1000", "--times", "1"])
    assert rc == 2 and "--paths: the run would need" in err and "1 kB available" in err


def test_block_states_are_the_slices_of_the_whole_run() -> None:
    whole = stream_states(123, 50)
    for first, n in ((0, 7), (7, 13), (49, 1)):
        np.testing.assert_array_equal(stream_states(123, n, first), whole[first:first + n])


def test_blocks_sized_by_work_keep_the_numbers(monkeypatch: pytest.MonkeyPatch) -> None:
    kw = {"params": PAPER_VEHICLE, "noise": PAPER_LOW, "x0": PAPER_X0, "tau": TAU0,
          "times": [0.5, 1.0], "n_paths": 2000, "seed": 5}
    ref = simulate(**kw)
    monkeypatch.setattr(integrators, "WORK_PER_CALL", 1)  # one chunk per thread per call
    small = simulate(**kw)
    np.testing.assert_array_equal(ref.mean, small.mean)
    np.testing.assert_array_equal(ref.cov, small.cov)


# --- interrupting a long run --------------------------------------------------------------
def test_sigint_stops_a_long_simulate_with_exit_130_and_no_output(tmp_path: Path) -> None:
    out = tmp_path / "out" / "run.rrd"
    proc = subprocess.Popen(
        [str(EXE), "simulate", "--paths", str(10**8), "--times", "0,50", "--progress",
         "--json", "--rerun", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path,
        preexec_fn=sigint_as_in_a_terminal)
    try:
        assert proc.stderr is not None
        seen = b""
        deadline = time.monotonic() + 120
        while b"path/s" not in seen and time.monotonic() < deadline:  # the bar has moved
            chunk = os.read(proc.stderr.fileno(), 4096)
            if not chunk:
                break
            seen += chunk
        assert b"path/s" in seen, seen.decode(errors="replace")
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stderr.decode(errors="replace")
    assert stdout == b""
    lines = [ln for ln in stderr.decode().replace("\r", "\n").splitlines()
             if ln.strip() and "path" not in ln]
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in stderr.decode()
    assert not out.exists()
    assert not out.parent.exists() or list(out.parent.iterdir()) == []


# --- numerically unstable steps -------------------------------------------------------------
X_FAST = np.array([0.0, 0.0, 1.0, 17.0, 0.0, 0.0])  # |ω| = 17 rad/s, |v| = 1 (issue 9)


def _em_speed_sq(dt: float, t_end: float) -> float:
    """E|v|² after noise-free Euler–Maruyama (the reference em_step): SPEC §1 says 1."""
    x = X_FAST.copy()
    for _ in range(round(t_end / dt)):
        x = x + drift(x, TAU0, PAPER_VEHICLE) * dt
    return float(np.sum(x[:3] ** 2))


def test_an_unstable_euler_step_is_refused_with_a_limit_that_works(capsys) -> None:  # type: ignore[no-untyped-def]
    t_end = 8.0
    assert _em_speed_sq(0.01, t_end) > 1e9  # the refusal is warranted: 3e10 where 1 holds
    with pytest.raises(UnstableStepError, match=r"dt = 0.01 s is too large .* use dt <= "):
        simulate(PAPER_VEHICLE, NOISE_FREE, X_FAST, TAU0, [t_end], 4, dt=0.01, seed=0)
    rc, out, err = _run(capsys, ["simulate", "--paths", "4", "--times", "8",
                                 "--x0", ",".join(map(str, X_FAST))])
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--dt" in err
    limit = float(err.split("use dt <= ")[1].split(" s")[0])
    assert 1.0 < _em_speed_sq(limit, t_end) < 10.0  # the stated limit keeps it under 10x
    # SRA1 is stable at 0.01 here (its growth is (ω dt)⁴/4 per step): no refusal.
    with warnings.catch_warnings():
        warnings.simplefilter("error", NumericalWarning)
        simulate(PAPER_VEHICLE, NOISE_FREE, X_FAST, TAU0, [t_end], 4, dt=0.01,
                 scheme="sra", seed=0)


def test_a_large_but_stable_step_warns(capsys: pytest.CaptureFixture[str]) -> None:
    x0 = [0.03, 0.04, 0.045, 0.8, 0.0, 0.0]
    with pytest.warns(NumericalWarning, match="keeps it under 1.5-fold"):
        simulate(PAPER_VEHICLE, PAPER_LOW, x0, TAU0, [100.0], 4, seed=0)
    rc, _, err = _run(capsys, ["simulate", "--paths", "4", "--times", "100", "--json",
                                 "--x0", ",".join(map(str, x0))])
    assert rc == 0 and err.startswith("warning: --dt:") and err.count("\n") == 1
    # The paper's own run (|ω| = 0.35 rad/s, EM, dt = 0.01, 100 s) is not warned about.
    with warnings.catch_warnings():
        warnings.simplefilter("error", NumericalWarning)
        simulate(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, TAU0, [100.0], 4, seed=0)


# --- the predictor far outside where the closure holds ---------------------------------------
def test_the_predictor_warns_far_into_the_closure_failure_regime(capsys) -> None:  # type: ignore[no-untyped-def]
    from auv_gym.moments import ClosureWarning, closure_angle, predict
    from auv_gym.noise import PAPER_HIGH, ROUGH_SEA

    # θ = (2/3) g t^1.5: 0.67 rad for eq. 10 at 100 s (README: P22 8% off), 6.7 at 10x.
    assert closure_angle(PAPER_HIGH, TAU0, PAPER_VEHICLE, 100.0) == pytest.approx(2 / 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ClosureWarning)
        predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, TAU0, [100.0])
    with pytest.warns(ClosureWarning, match="6.7 rad"):
        predict(PAPER_VEHICLE, ROUGH_SEA, PAPER_X0, TAU0, [100.0])
    gamma = ",".join(f"{g:g}" for g in ROUGH_SEA.gamma)
    rc, out, err = _run(capsys, ["predict", "--gamma", gamma, "--times", "100", "--json"])
    assert rc == 0 and out.count("\n") == 1
    assert err.startswith("warning: predict: the Gaussian closure") and err.count("\n") == 1


def test_rerun_outputs_say_where_they_went(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "p.rrd"
    rc, _, err = _run(capsys, ["predict", "--times", "0,1", "--rerun", str(path)])
    assert rc == 0 and path.is_file() and err == f"wrote {path}\n"


# --- outputs never torn: recordings --------------------------------------------------------
# The End message of this recording carries a ~77 kB footer (manifest) after ~700 kB of
# data: cut 30 kB is inside the footer, 200 kB inside the data. The limited run is a child
# process (the limit and SIGXFSZ set in it alone, a timeout on it), so a writer that hung
# on the full disk would fail this test instead of stopping the suite.
@pytest.mark.parametrize("cut", [30_000, 200_000])
def test_a_full_disk_is_exit_1_and_no_final_file(capsys, tmp_path, cut) -> None:  # type: ignore[no-untyped-def]
    resource = pytest.importorskip("resource", reason="RLIMIT_FSIZE needs a POSIX system")
    if not hasattr(signal, "SIGXFSZ"):
        pytest.skip("no SIGXFSZ on this platform")
    argv = ["predict", "--times", "0,5", "--json", "--rerun"]
    rc, _, _ = _run(capsys, [*argv, str(tmp_path / "full.rrd")])
    assert rc == 0
    size = (tmp_path / "full.rrd").stat().st_size  # the whole file (±tens of bytes)
    dest = tmp_path / "cut.rrd"
    _, hard = resource.getrlimit(resource.RLIMIT_FSIZE)

    def limit() -> None:  # in the child only
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (size - cut, hard))

    code = "import sys; from auv_gym.cli import main; sys.exit(main(sys.argv[1:]))"
    res = subprocess.run([sys.executable, "-c", code, *argv, str(dest)], capture_output=True,
                         text=True, timeout=120, preexec_fn=limit)
    err = res.stderr
    assert res.returncode == 1 and err.count("\n") == 1, err
    assert err.startswith("error: --rerun: writing"), err
    assert "nothing was written under that name" in err
    assert not dest.exists()
    assert res.stdout == ""  # the JSON is printed after the recording is written


HUNG_AT_EXIT = """
import atexit, sys, time
from auv_gym import cli, rerun_log
def dead_sink(self):
    raise RuntimeError("the data did not reach the file (simulated dead sink)")
rerun_log.Recording._flush = dead_sink
atexit.register(time.sleep, 600)  # stands in for Rerun's shutdown blocking on the sink
sys.exit(cli.main(sys.argv[1:]))
"""


def test_a_failed_sink_ends_the_process_without_the_at_exit_shutdown(tmp_path: Path) -> None:
    # Rerun's at-exit shutdown flushes every sink and once blocked for ever on the sink
    # a full disk had killed (CI): the command line ends without it when a sink failed.
    dest = tmp_path / "dead.rrd"
    res = subprocess.run([sys.executable, "-c", HUNG_AT_EXIT, "predict", "--times", "0,1",
                          "--rerun", str(dest)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1, res.stderr
    assert res.stderr.startswith("error: --rerun: writing") and res.stderr.count("\n") == 1
    assert "simulated dead sink" in res.stderr and not dest.exists()


def test_a_torn_footer_is_caught_before_the_rename(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from auv_gym import rerun_log as rl

    # Rerun reports a failed footer write only in its log: the read-back check must catch it.
    real = rl.Recording._finalize

    def finalize_then_tear(self):  # type: ignore[no-untyped-def]
        real(self)
        with open(self.partial_path, "r+b") as f:
            f.truncate(self.partial_path.stat().st_size - 3)

    path = tmp_path / "torn.rrd"
    path.write_bytes(b"old")  # an older file of that name stays as it was
    monkeypatch.setattr(rl.Recording, "_finalize", finalize_then_tear)
    with pytest.raises(rl.RecordingWriteError, match="footer"), rl.Recording(path) as rec:
        rl.log_scalars(rec, "train/x", np.arange(50), np.arange(50.0))
    assert path.read_bytes() == b"old"
    assert len(rl.partial_files(path)) == 1  # the data is kept for recover()


def test_concurrent_writers_of_one_file_never_mix(tmp_path: Path) -> None:
    from auv_gym import rerun_log as rl

    path = tmp_path / "same.rrd"
    a, b = rl.Recording(path), rl.Recording(path)
    assert a.partial_path != b.partial_path
    for k in range(5):  # interleaved writes and flushes
        idx = np.arange(10 * k, 10 * (k + 1))
        rl.log_scalars(a, "train/x", idx, idx * 1.0)
        rl.log_scalars(b, "train/x", idx, idx * -1.0)
        a.flush()
        b.flush()
    assert sorted(rl.partial_files(path)) == sorted([a.partial_path, b.partial_path])
    a.close()
    b.close()  # the last complete writer wins, whole
    _, v = rl.read_scalars(path, "train/x")
    np.testing.assert_array_equal(v, -np.arange(50.0))
    assert os.listdir(tmp_path) == ["same.rrd"]
    killed = rl.Recording(path)  # a writer that never finishes is found under its name
    assert rl.partial_files(path) == [killed.partial_path]
    assert rl.final_name(killed.partial_path) == "same.rrd"
    killed.flush()
    assert rl.recover(killed.partial_path).name == "same.recovered.rrd"


# --- outputs never torn: paper --out -----------------------------------------------------------
def test_paper_out_is_staged_and_refuses_an_empty_name(capsys, tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from auv_gym import paper
    from auv_gym.outputs import MANIFEST

    rc, out, err = _run(capsys, ["paper", "--out", "", "--paths", "2"])
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--out" in err
    # The crash run below asks for the same numbers: it gets the first run's reproduction
    # (the library's, computed once; the Fokker–Planck solves are most of its cost) and
    # is left to crash where it writes.
    real, memo = paper.reproduce, {}

    def reproduce_once(**kw):  # type: ignore[no-untyped-def]
        key = repr(sorted(kw.items()))
        if key not in memo:
            memo[key] = real(**kw)
        return memo[key]

    monkeypatch.setattr(paper, "reproduce", reproduce_once)
    dest = tmp_path / "results"
    argv = ["paper", "--out", str(dest), "--paths", "2", "--dt", "0.05"]
    assert _run(capsys, argv)[0] == 0
    before = {p.name: p.read_bytes() for p in dest.iterdir()}
    assert MANIFEST in before and "report.md" in before

    def crash_after_one_figure(rep, out_dir):  # type: ignore[no-untyped-def]
        (Path(out_dir) / "fig3.png").write_bytes(b"")  # a 0-byte figure, then a crash
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(paper, "write_figures", crash_after_one_figure)
    rc, out, err = _run(capsys, argv)
    assert rc == 1 and err.count("\n") == 1 and "No space left on device" in err
    assert {p.name: p.read_bytes() for p in dest.iterdir()} == before  # untouched
    assert sorted(os.listdir(tmp_path)) == ["results"]  # no staging folder left
    assert len(memo) == 1  # both runs asked for the one reproduction
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    rc, _, err = _run(capsys, ["paper", "--out", str(mine), "--paths", "2"])
    assert rc == 2 and "not written by auv-gym" in err and (mine / "notes.txt").exists()


# --- start-up: --version, lazy imports that keep gym.make working ------------------------------
def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    import auv_gym

    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out == f"auv-gym {auv_gym.__version__}\n"


LAZY = """
import sys
from auv_gym import cli
assert cli.main(["predict", "--times", "0,1", "--json"]) == 0
heavy = sorted({m.split(".")[0] for m in sys.modules} & {"gymnasium", "numba", "rerun",
                                                        "matplotlib", "torch", "sympy"})
assert heavy == [], heavy
import gymnasium as gym  # imported after auv_gym: the hook registers the ids
env = gym.make("AUVStabilize-v0")
print(type(env.unwrapped).__name__)
"""


def test_predict_imports_nothing_heavy_and_gym_make_still_works() -> None:
    res = subprocess.run([sys.executable, "-c", LAZY], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().endswith("AUVStabilizeEnv")


HELP_ONLY = """
import contextlib, io, sys
from auv_gym import cli
with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
    cli.main(["--help"])
heavy = sorted(m for m in sys.modules if m.split(".")[0] in {"gymnasium", "numba", "rerun",
               "matplotlib", "torch", "sympy", "ray", "osqp"} or m == "scipy.linalg")
print(heavy)
"""


def test_help_imports_nothing_heavy() -> None:
    # `auv-gym --help` lists the controllers, so it imports auv_gym.control: that module
    # (and control.mpc) import scipy.linalg where they use it, not at import (issue 16).
    res = subprocess.run([sys.executable, "-c", HELP_ONLY], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_feasible_but_absurd_requests_are_refused(capsys: pytest.CaptureFixture[str],
                                                  tmp_path: Path) -> None:
    """A million recorded sample paths fit in memory but not in a recording one can open;
    a billion benchmark runs do not fit at all: both are one line, exit 2, before work."""
    rc, out, err = _run(capsys, ["simulate", "--paths", "10", "--times", "0,1",
                                 "--rerun", str(tmp_path / "a.rrd"), "--rerun-paths",
                                 str(10**6)])
    assert rc == 2 and out == "" and err.count("\n") == 1 and "at most 1000" in err, err
    rc, out, err = _run(capsys, ["bench", "estimators", "--runs", str(10**9)])
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "--runs" in err and "GiB" in err, err
