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
