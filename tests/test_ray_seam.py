"""The executor seam without Ray: thread and process pools give bitwise the local
Monte Carlo (numba and numpy backends, partial last chunks, per-path x0, recorded paths);
executors that cannot work are refused with a message naming the problem."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing

import numpy as np
import pytest

from auv_gym import executors, mc_distributed
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.integrators import NUMBA_CHUNK, NUMPY_CHUNK, sample_paths, simulate
from auv_gym.noise import AdditiveNoise

NOISE = AdditiveNoise((0.04, 0.02, 0.04, 0.01, 0.01, 0.008))
TAU = np.array([1.0, -2.0, 0.5, 0.01, 0.0, -0.02])


def _kw(n: int, backend: str, scheme: str = "em", **extra: object) -> dict:
    return {"params": PAPER_VEHICLE, "noise": NOISE, "x0": PAPER_X0, "tau": TAU,
            "times": [0.0, 0.3, 0.3, 1.0], "n_paths": n, "dt": 0.01, "scheme": scheme,
            "seed": 11, "backend": backend, **extra}


def _same(a, b) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.cov, b.cov)
    assert a.seed == b.seed and a.paths == b.paths


@pytest.mark.parametrize(("backend", "n", "scheme"), [
    ("numba", 5 * NUMBA_CHUNK + 37, "em"),  # last chunk of 37 paths: merged on the driver
    ("numba", 6 * NUMBA_CHUNK, "sra"),  # only whole chunks: all remote
    ("numba", 2, "em"),
])
def test_thread_pool_gives_the_local_numbers_bitwise(backend: str, n: int,
                                                     scheme: str) -> None:
    ref = simulate(**_kw(n, backend, scheme))
    for workers in (1, 3):
        with cf.ThreadPoolExecutor(workers) as pool:
            _same(ref, simulate(executor=pool, **_kw(n, backend, scheme)))


def test_any_split_into_units_gives_the_same_numbers(monkeypatch: pytest.MonkeyPatch,
                                                     ) -> None:
    """One chunk per unit, or all in one: the merge is per chunk, so the same bits."""
    n = 9 * NUMBA_CHUNK + 1
    ref = simulate(**_kw(n, "numba"))
    for per_worker in (1, 100):
        monkeypatch.setattr(mc_distributed, "UNITS_PER_WORKER", per_worker)
        with cf.ThreadPoolExecutor(2) as pool:
            _same(ref, simulate(executor=pool, **_kw(n, "numba")))


def test_process_pool_gives_the_local_numbers_bitwise() -> None:
    """Real worker processes (spawned), both backends, per-path x0 and sample paths."""
    rng = np.random.default_rng(3)
    n = 3 * NUMBA_CHUNK + 5
    x0 = PAPER_X0 + 0.01 * rng.standard_normal((n, 6))
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        _same(simulate(**_kw(n, "numba", x0=x0)),
              simulate(executor=pool, **_kw(n, "numba", x0=x0)))
        m = NUMPY_CHUNK + 3  # two numpy chunks, the last partial
        _same(simulate(**_kw(m, "numpy", "sra")),
              simulate(executor=pool, **_kw(m, "numpy", "sra")))
        kw = _kw(n, "numba", x0=x0)
        np.testing.assert_array_equal(sample_paths(**kw),
                                      sample_paths(executor=pool, **kw))


def test_ordered_map_yields_in_item_order_whatever_finishes_first() -> None:
    with cf.ThreadPoolExecutor(4) as pool:
        got = list(executors.ordered_map(pool, _slow_square, range(12), shared=0.0,
                                         window=5))
    assert got == [i * i for i in range(12)]
    assert list(executors.ordered_map("local", _slow_square, [3, 1], shared=0.0)) == [9, 1]


def _slow_square(delay: float, i: int) -> int:
    import time

    time.sleep(delay + 0.002 * (12 - i))  # later items finish first
    return i * i


def test_executors_that_cannot_work_are_refused_with_the_reason() -> None:
    with pytest.raises(executors.ExecutorError, match="'spawn'"), \
            cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as p:
        executors.resolve(p)
    with pytest.raises(executors.ExecutorError, match="executor must be"):
        executors.resolve("threads")
    with pytest.raises(executors.ExecutorError, match="executor must be"):
        simulate(executor=4, **_kw(4, "numba"))
    with pytest.raises(executors.ExecutorError, match="not an address"):
        executors._probe("ray://nowhere")


def _without_wall_times(d: dict) -> dict:
    return {k: (_without_wall_times(v) if isinstance(v, dict) else v)
            for k, v in d.items() if "wall" not in k}


class CountingPool(cf.ThreadPoolExecutor):
    """A thread pool that counts the tasks handed to it."""

    def __init__(self, n: int) -> None:
        super().__init__(n)
        self.submitted = 0

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def,override]
        self.submitted += 1
        return super().submit(fn, *args, **kwargs)


def test_benchmark_rows_on_a_pool_are_the_local_rows_one_task_per_run() -> None:
    """Each truth run of each estimator's row (stochastic EnKF included, seeded by its run
    index) is a task of its own, the open-loop predictor one task: every number but the
    measured step times is the local run's."""
    from auv_gym.estimators.bench import benchmark
    from auv_gym.estimators.report import bench_scenario

    sc = bench_scenario("paper-high").replace(t_end=0.6)
    kw = {"estimators": ["ekf1", "enkf", "predictor"], "n_runs": 3, "seed": 4}
    ref = benchmark(sc, **kw).as_dict(full=True)
    with CountingPool(2) as pool:
        got = benchmark(sc, executor=pool, **kw).as_dict(full=True)
    assert pool.submitted == 3 + 3 + 1
    assert list(got["estimators"]) == ["ekf1", "enkf", "predictor"]
    assert _without_wall_times(got) == _without_wall_times(ref)


def test_a_stochastic_run_depends_on_its_seed_and_index_only() -> None:
    """The EnKF on truth run i of a 3-run benchmark is the EnKF with the run seed of i on
    that run alone (a fresh estimator), and two runs' streams differ."""
    from auv_gym.estimators.bench import (
        estimator_seed,
        make_estimator,
        run_resolved,
        run_seed,
    )
    from auv_gym.estimators.registry import resolve
    from auv_gym.estimators.report import bench_scenario
    from auv_gym.estimators.runner import run_estimator
    from auv_gym.estimators.truth import simulate_truth

    sc = bench_scenario("paper-high").replace(t_end=0.4)
    truth = simulate_truth(sc, 3, seed=2)
    row = run_resolved(resolve("enkf"), sc, truth, {"n_members": 10}, 2)
    base = estimator_seed(2, "enkf")
    for i in (2, 0):
        alone = run_estimator(make_estimator("enkf", sc, n_members=10,
                                             seed=run_seed(base, i)),
                              truth.subset(slice(i, i + 1)))
        np.testing.assert_array_equal(row.x[i], alone.x[0])
        np.testing.assert_array_equal(row.P[i], alone.P[0])
    assert run_seed(base, 0) != run_seed(base, 1)


def _script(name: str):  # type: ignore[no-untyped-def]
    """scripts/<name>.py, imported from its path (a script, not a module of a package)."""
    import importlib.util
    import pathlib
    import sys

    path = pathlib.Path(__file__).parents[1] / "scripts" / f"{name}.py"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
        sys.modules[name] = mod
        spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return sys.modules[name]


def _suite_table():  # type: ignore[no-untyped-def]
    return _script("suite_table")


#: A few cells of the suite table: a state cell (vector env rows), a cell that cannot
#: serve (its reason is its row) and a sensor-mode cell (LQR on the raw readings:
#: single-env episodes).
SUITE_CELLS = [("AUVStabilize-v0", "wrench", "lqr", "state"),
               ("AUVStabilize-v0", "torpedo", "lqr", "state"),
               ("AUVStabilize-v0", "wrench", "lqr", "sensors")]


def test_suite_table_cells_on_a_pool_are_the_local_rows() -> None:
    """Each cell a task (one worker thread: two threads each driving numba's OpenMP
    kernels oversubscribe this 2-core machine; the order of results is tested above)."""
    st = _suite_table()
    ref = list(st.run_cells(SUITE_CELLS, 3, 2, 5))
    with CountingPool(1) as pool:
        got = list(st.run_cells(SUITE_CELLS, 3, 2, 5, executor=pool))
    assert pool.submitted == len(SUITE_CELLS)
    assert "error" in ref[1] and "returns" in ref[0] and "returns" in ref[2]
    assert got == ref


@pytest.mark.parametrize(("policy", "obs", "noise"), [("lqr", "state", "paper-high"),
                                                      ("lqg", "sensors", "correlated")])
def test_evaluation_on_a_pool_is_the_local_evaluation(policy: str, obs: str,
                                                      noise: str) -> None:
    """Episodes in groups on worker threads, each group on its own copy of env and policy
    (episode k depends on its seed alone): the same metrics to the bit."""
    from auv_gym.evaluation import evaluate_policy, load_policy, make_env

    env = make_env("AUVStabilize-v0", "wrench", obs, noise, max_episode_steps=40)
    pol = load_policy(policy, env)
    ref = evaluate_policy(env, pol, 5, 3, policy_name=policy)
    with cf.ThreadPoolExecutor(2) as pool:
        got = evaluate_policy(env, pol, 5, 3, policy_name=policy, executor=pool)
    assert got == ref


PPO_TINY = {"n_timesteps": 128, "policy": "MlpPolicy", "n_envs": 2,
            "normalize": {"norm_obs": True, "norm_reward": True}, "eval_freq": 0,
            "n_steps": 32, "batch_size": 64, "n_epochs": 1,
            "policy_kwargs": {"net_arch": [8], "activation_fn": "tanh"}}


def tiny_sweep_settings():  # type: ignore[no-untyped-def]
    from auv_gym.sweep import SweepSettings

    return SweepSettings(eval_episodes=2, hyperparams={"ppo": PPO_TINY})


@pytest.mark.slow
def test_sweep_writes_train_outputs_scores_statistics_and_resumes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """One trial: the train folder, its score against the best classical controller
    (rl.stats), the summary; run again, nothing is trained again and the summary is the
    same."""
    import json

    from auv_gym.rl.stats import normalized_score
    from auv_gym.sweep import run_sweep

    out = tmp_path / "sweep"
    first = run_sweep(["ppo"], ["AUVStabilize-v0"], [0], out, tiny_sweep_settings())
    trial = out / "AUVStabilize-v0" / "ppo-0"
    for name in ("last_model.zip", "metadata.json"):
        assert (trial / name).is_file()
    score = json.loads((out / "AUVStabilize-v0" / "ppo-0.json").read_text())
    ref = json.loads((out / "AUVStabilize-v0" / "reference.json").read_text())
    best = max(ref["returns"], key=lambda k: np.mean(ref["returns"][k]))
    assert first["reference"]["AUVStabilize-v0"] == best
    assert "lqg" in ref["skipped"]  # needs sensors: said, not silently dropped
    want = normalized_score(score["returns"], ref["returns"][best])
    np.testing.assert_array_equal(first["scores"]["ppo"]["AUVStabilize-v0"], [want])
    assert first["trials"] == {"total": 1, "run": 1, "reused": 0}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["statistics"]["methods"]["ppo"]["runs"] == {"AUVStabilize-v0": 1}
    stamp = (trial / "metadata.json").stat().st_mtime_ns
    again = run_sweep(["ppo"], ["AUVStabilize-v0"], [0], out, tiny_sweep_settings())
    assert again["trials"] == {"total": 1, "run": 0, "reused": 1}
    assert (trial / "metadata.json").stat().st_mtime_ns == stamp
    assert again["statistics"] == first["statistics"]


@pytest.mark.slow
def test_ctrl_c_in_a_sweep_leaves_no_half_written_trial_and_it_resumes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A real SIGINT while the second trial trains: KeyboardInterrupt, no folder or score
    of that trial under its final name, no summary; run again, only it is trained."""
    import signal
    import threading
    import time

    from auv_gym.sweep import run_sweep

    out = tmp_path / "sweep"
    task = out / "AUVStabilize-v0"
    main = threading.main_thread().ident
    assert main is not None

    def interrupt() -> None:  # once the second trial's staging folder exists
        deadline = time.monotonic() + 300
        while not list(task.glob(".ppo-1.*.partial")) and time.monotonic() < deadline:
            time.sleep(0.002)
        signal.pthread_kill(main, signal.SIGINT)

    # Python's own SIGINT handler, as in a command-line process (a Ray session started by
    # an earlier test of this process may have installed its own)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        watcher = threading.Thread(target=interrupt, daemon=True)
        watcher.start()
        with pytest.raises(KeyboardInterrupt):
            run_sweep(["ppo"], ["AUVStabilize-v0"], [0, 1], out, tiny_sweep_settings())
        watcher.join()
    finally:
        signal.signal(signal.SIGINT, before)
    assert (task / "ppo-0" / "metadata.json").is_file()
    assert not (task / "ppo-1").exists() and not (task / "ppo-1.json").exists()
    assert not list(task.glob(".ppo-1.*"))  # the staging folder is gone too
    assert not (out / "summary.json").exists()
    again = run_sweep(["ppo"], ["AUVStabilize-v0"], [0, 1], out, tiny_sweep_settings())
    assert again["trials"] == {"total": 2, "run": 1, "reused": 1}
    assert (task / "ppo-1" / "metadata.json").is_file()
    assert len(again["scores"]["ppo"]["AUVStabilize-v0"]) == 2


def test_rl_evaluation_table_cells_on_a_pool_are_the_local_cells() -> None:
    """compute_table's (scenario, policy) cells, each a task: the same table but the
    measured wall times."""
    from auv_gym.rl.evaluate_table import compute_table

    args = ({"zero": "zero", "lqr": "lqr"}, {"rough-sea": "rough-sea"}, 2, 3, False)
    ref = compute_table(*args)
    with CountingPool(1) as pool:
        got = compute_table(*args, executor=pool)
    assert pool.submitted == 2
    assert got["scenarios"]["rough-sea"]["best_classical"] == "lqr"
    assert "vs_best_classical" in got["scenarios"]["rough-sea"]["policies"]["zero"]
    assert _without_wall_times(got) == _without_wall_times(ref)
