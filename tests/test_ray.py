"""Ray as an executor, on a local Ray instance with 2 CPUs started once for this module.

Oracles: the local run of the same call (bitwise: mean, covariance, benchmark rows,
evaluation metrics), the operating system (a worker process really killed with SIGKILL),
and the command line's contract (one line, exit status 2)."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
import warnings

import numpy as np
import pytest

ray = pytest.importorskip("ray")
psutil = pytest.importorskip("psutil")

from auv_gym import cli, executors  # noqa: E402
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0  # noqa: E402
from auv_gym.integrators import NUMBA_CHUNK, NUMPY_CHUNK, NumericalWarning, simulate  # noqa: E402
from auv_gym.noise import AdditiveNoise  # noqa: E402

NOISE = AdditiveNoise((0.04, 0.02, 0.04, 0.01, 0.01, 0.008))


@pytest.fixture(scope="module")
def local_ray():  # type: ignore[no-untyped-def]
    started = not ray.is_initialized()
    if started:
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
                 configure_logging=False, object_store_memory=200 * 2**20)
    yield ray
    if started:
        ray.shutdown()


def _kw(n: int, backend: str = "numba", **extra: object) -> dict:
    return {"params": PAPER_VEHICLE, "noise": NOISE, "x0": PAPER_X0, "tau": np.zeros(6),
            "times": [0.0, 0.5, 2.0], "n_paths": n, "dt": 0.01, "seed": 5,
            "backend": backend, **extra}


def _same(a, b) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.cov, b.cov)


def test_ray_gives_the_local_monte_carlo_bitwise_with_one_or_two_workers(local_ray,
                                                                          ) -> None:
    n = 9 * NUMBA_CHUNK + 19
    ref = simulate(**_kw(n))
    one = executors.RayExecutor(cpus_per_task=2)  # 2 CPUs each: one task at a time
    two = executors.RayExecutor()  # 1 CPU each: two at a time
    assert (one.workers, two.workers) == (1, 2)
    _same(ref, simulate(executor=one, **_kw(n)))
    _same(ref, simulate(executor=two, **_kw(n)))
    _same(ref, simulate(executor="ray", **_kw(n)))
    m = NUMPY_CHUNK + 1
    _same(simulate(**_kw(m, "numpy")), simulate(executor=two, **_kw(m, "numpy")))


def test_a_killed_worker_is_retried_and_the_result_is_unchanged(local_ray) -> None:
    """A worker process running a Monte Carlo task is SIGKILLed; Ray runs the task again
    elsewhere and the merged statistics are still bitwise the local run's. (Only this
    module's instance's workers are candidates; if the fixture joined a Ray instance
    started elsewhere, its workers are not this process's children and the test fails
    with 'no worker was caught'.)"""
    kw = _kw(16 * NUMBA_CHUNK, times=[10.0, 40.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        ref = simulate(**kw)
        box: dict[str, object] = {}

        def run() -> None:
            try:
                box["res"] = simulate(executor=executors.RayExecutor(max_retries=3), **kw)
            except BaseException as e:  # reported by the test below
                box["err"] = e

        th = threading.Thread(target=run)
        th.start()
        killed = None
        deadline = time.monotonic() + 60
        while killed is None and th.is_alive() and time.monotonic() < deadline:
            # this test's own workers only (descendants of this process, which started
            # the local instance): other sessions on the machine may run Ray too
            for p in psutil.Process().children(recursive=True):
                try:
                    cmd = p.cmdline()
                except psutil.Error:  # ended meanwhile
                    continue
                if cmd and cmd[0].startswith("ray::_ray_call"):
                    os.kill(p.pid, signal.SIGKILL)
                    killed = p.pid
                    break
            time.sleep(0.005)
        th.join(120)
    assert killed is not None, "no worker was caught running a task"
    assert not psutil.pid_exists(killed) or psutil.Process(killed).status() == "zombie"
    assert "err" not in box, box.get("err")
    _same(ref, box["res"])


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_simulate_ray_prints_the_local_json(local_ray, capsys) -> None:  # type: ignore[no-untyped-def]
    argv = ["simulate", "--paths", str(3 * NUMBA_CHUNK + 1), "--times", "0.5,1",
            "--seed", "3", "--json"]
    rc, local, _ = _cli(capsys, *argv)
    assert rc == 0
    rc, remote, err = _cli(capsys, *argv, "--ray")
    assert rc == 0, err
    assert json.loads(remote) == json.loads(local)


@pytest.mark.parametrize("address", ["ray://127.0.0.1:9", "127.0.0.1:9"])
def test_an_unreachable_address_is_one_line_exit_2(local_ray, capsys, address) -> None:  # type: ignore[no-untyped-def]
    rc, out, err = _cli(capsys, "simulate", "--paths", "4", "--times", "1", "--ray",
                        address)
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--ray" in lines[0] and "127.0.0.1:9" in lines[0]
    assert "cannot reach" in lines[0]


def _without_wall_times(d: dict) -> dict:
    return {k: (_without_wall_times(v) if isinstance(v, dict) else v)
            for k, v in d.items() if "wall" not in k}


@pytest.mark.parametrize(("script", "address"), [("suite_table", "ray://127.0.0.1:9"),
                                                 ("eval_table", "127.0.0.1:9")])
def test_table_scripts_refuse_an_unreachable_address_in_one_line(capsys, tmp_path, script,  # type: ignore[no-untyped-def]
                                                                 address) -> None:
    from test_ray_seam import _script

    out = tmp_path / "out"
    rc = _script(script).main(["--ray", address, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot reach" in err[0] and address in err[0]
    assert not out.exists()


def test_a_local_instance_that_fails_to_start_is_one_line_exit_2(capsys, monkeypatch,  # type: ignore[no-untyped-def]
                                                                 ) -> None:
    """Ray's own startup failure on a loaded machine (a plain Exception from ray.init,
    its wording standing in here) is one line with exit status 2, not a traceback."""
    def fail(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise Exception("The current node timed out during startup. This could happen "
                        "because some of the raylet failed to startup\nmore detail")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", fail)
    monkeypatch.setattr(ray, "shutdown", lambda: None)
    rc, out, err = _cli(capsys, "simulate", "--paths", "4", "--times", "1", "--ray")
    lines = err.strip().splitlines()
    assert rc == 2 and out == "" and len(lines) == 1
    assert "--ray" in lines[0] and "timed out during startup" in lines[0]


def test_benchmark_rows_on_ray_are_the_local_rows(local_ray) -> None:  # type: ignore[no-untyped-def]
    from auv_gym.estimators.bench import benchmark
    from auv_gym.estimators.report import bench_scenario

    sc = bench_scenario("dvl-gaps").replace(t_end=1.5)
    kw = {"estimators": ["ekf2", "pf", "predictor"], "n_runs": 2, "seed": 9,
          "options": {"pf": {"n_particles": 50}}}
    ref = benchmark(sc, **kw).as_dict(full=True)
    got = benchmark(sc, executor="ray", **kw).as_dict(full=True)
    assert _without_wall_times(got) == _without_wall_times(ref)


def test_suite_table_cells_on_ray_are_the_local_rows(local_ray) -> None:  # type: ignore[no-untyped-def]
    """scripts/suite_table.py's cells as Ray tasks (the script imported from its path:
    its module is shipped to the workers by value)."""
    from test_ray_seam import SUITE_CELLS, _suite_table

    st = _suite_table()
    ref = list(st.run_cells(SUITE_CELLS, 3, 2, 5))
    assert list(st.run_cells(SUITE_CELLS, 3, 2, 5, executor="ray")) == ref


def test_evaluate_ray_prints_the_local_metrics(local_ray, capsys) -> None:  # type: ignore[no-untyped-def]
    argv = ["evaluate", "--policy", "lqr", "--episodes", "3", "--seed", "2", "--json"]
    rc, local, err = _cli(capsys, *argv)
    assert rc == 0, err
    rc, remote, err = _cli(capsys, *argv, "--ray")
    assert rc == 0, err
    assert json.loads(remote) == json.loads(local)
    rc, _, err = _cli(capsys, *argv, "--ray", "--rerun", "x.rrd")
    assert rc == 2 and "--ray" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_sweep_trial_on_ray_is_the_local_trial_and_resumes(local_ray, capsys, tmp_path,  # type: ignore[no-untyped-def]
                                                          ) -> None:
    """A trial trained in a Ray worker; its files removed as after an interruption;
    the sweep run again here trains only that trial and gets the same returns."""
    import yaml
    from test_ray_seam import tiny_sweep_settings

    from auv_gym.rl.train import ENV_ID
    from auv_gym.sweep import run_sweep

    st = tiny_sweep_settings()
    hp = tmp_path / "ppo.yml"
    hp.write_text(yaml.safe_dump({ENV_ID: st.hyperparams["ppo"]}))
    out = tmp_path / "sweep"
    rc, printed, err = _cli(capsys, "sweep", "--algos", "ppo", "--seeds", "0", "--out",
                            str(out), "--eval-episodes", "2", "--hyperparams",
                            f"ppo={hp}", "--ray")
    assert rc == 0, err
    assert "1 run now" in printed and "IQM" in printed
    score = out / ENV_ID / "ppo-0.json"
    remote = json.loads(score.read_text())
    summary = json.loads((out / "summary.json").read_text())
    score.unlink()
    again = run_sweep(["ppo"], [ENV_ID], [0], out, st)
    assert again["trials"] == {"total": 1, "run": 1, "reused": 0}
    assert json.loads(score.read_text())["returns"] == remote["returns"]
    assert again["statistics"] == summary["statistics"]
