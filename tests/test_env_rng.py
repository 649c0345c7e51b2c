"""The vector env's per-row random streams (xoshiro256++ + ziggurat): the N(0, 1) law,
independence of rows, seeding, and the stream-driven kernel against the z-driven one."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from auv_gym.envs.config import StabilizeConfig
from auv_gym.envs.kernel import (
    advance,
    advance_streams,
    advance_streams_parallel,
    config_params,
)
from auv_gym.envs.rng import ZIGGURAT_R, fill_rows, seed_streams


@pytest.fixture(scope="module")
def sample():
    """2,000,000 normals from 40 streams."""
    st = seed_streams(np.random.default_rng(2026), 40)
    out = np.empty((40, 50_000))
    fill_rows(st, out)
    return out


def test_normals_have_the_standard_normal_law(sample):
    x = sample.ravel()
    n = x.size
    assert abs(x.mean()) < 5 / np.sqrt(n)
    assert abs(x.var() - 1) < 5 * np.sqrt(2 / n)
    assert abs(stats.skew(x)) < 5 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(x)) < 5 * np.sqrt(24 / n)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # 200 equiprobable bins: chi-square with 199 degrees of freedom
    edges = stats.norm.ppf(np.linspace(0, 1, 201))
    counts = np.histogram(x, edges)[0]
    assert stats.chisquare(counts).pvalue > 1e-3
    # the tail beyond the ziggurat's base edge r, drawn by a separate algorithm
    for c in (ZIGGURAT_R, 4.2):
        p = 2 * stats.norm.sf(c)
        frac = np.mean(np.abs(x) > c)
        assert abs(frac - p) < 5 * np.sqrt(p * (1 - p) / n), (c, frac, p)


def test_rows_are_independent(sample):
    c = np.corrcoef(sample[:10])
    off = c[~np.eye(10, dtype=bool)]
    assert np.all(np.abs(off) < 5 / np.sqrt(sample.shape[1]))
    # and a row's successive draws are uncorrelated (lag 1)
    r = np.corrcoef(sample[0, :-1], sample[0, 1:])[0, 1]
    assert abs(r) < 5 / np.sqrt(sample.shape[1])


def test_seeding_and_stream_continuation():
    a = seed_streams(np.random.default_rng(5), 6)
    b = seed_streams(np.random.default_rng(5), 6)
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.uint64 and np.all(a.any(axis=1))
    assert not np.array_equal(a, seed_streams(np.random.default_rng(6), 6))
    one = np.empty((6, 20))
    fill_rows(a, one)
    two = np.empty((6, 2, 10))
    fill_rows(b, two)
    np.testing.assert_array_equal(one, two.reshape(6, 20))  # same stream, same order
    np.testing.assert_array_equal(a, b)  # states advanced alike


@pytest.mark.parametrize("kw", [{}, {"scheme": "em", "disturbance": {"std": 1.0}}])
def test_stream_kernel_equals_z_kernel_and_parallel_equals_serial(kw):
    cfg = StabilizeConfig.from_kwargs(**kw)
    n, k = 33, cfg.normals_per_substep
    rng = np.random.default_rng(1)
    x0 = rng.uniform(-0.5, 0.5, (n, 6))
    tau = rng.uniform(-20, 20, (n, 6))
    d0 = rng.standard_normal((n, 6))

    def run(fn, streams, z):
        x, pose, d = x0.copy(), np.tile([0, 0, 0, 1.0, 0, 0, 0], (n, 1)), d0.copy()
        dm, traj = np.zeros((n, 6)), np.zeros((n, 11, 6))
        args = (x, pose, d, tau, z, config_params(cfg, True), dm, traj)
        if streams is None:
            fn(*args)
        else:
            fn(*args, streams)
        return x, pose, d, dm, traj

    s = seed_streams(rng, n)
    z = np.empty((n, cfg.substeps, k))
    fill_rows(s.copy(), z)
    ref = run(advance, None, z)
    s1, s2 = s.copy(), s.copy()
    ser = run(advance_streams, s1, np.empty_like(z))
    par = run(advance_streams_parallel, s2, np.empty_like(z))
    for r, a, b in zip(ref, ser, par):
        np.testing.assert_array_equal(a, r)
        np.testing.assert_array_equal(b, r)
    np.testing.assert_array_equal(s1, s2)
