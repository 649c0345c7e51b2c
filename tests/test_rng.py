"""The kernels' random numbers (auv_gym._rng) and the candidates measured against them
(auv_gym._rng_candidates): xoshiro256++ and xoshiro256** against their
reference C code, the ziggurat's tables against numpy's, the N(0, 1) law of the kernels'
generator and of the Box–Muller and inversion (AS241) alternatives (moments, KS,
chi-square, tails), AS241 against scipy's independent ``ndtri``, lane-wise fills against
the scalar draw loop, independence across the per-path streams of the seed contract, and
that a Monte Carlo path depends only on (seed, path index)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special, stats

from auv_gym import _rng, _rng_candidates
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.integrators import sample_paths, stream_states
from auv_gym.noise import PAPER_HIGH

N_SIGMA = 5.0
MASK = (1 << 64) - 1


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & MASK


def _advance(s: list[int]) -> None:
    t = (s[1] << 17) & MASK
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)


def _plusplus(state: list[int], n: int) -> list[int]:
    """xoshiro256++ transcribed from Blackman & Vigna's reference C code."""
    s, out = list(state), []
    for _ in range(n):
        out.append((_rotl((s[0] + s[3]) & MASK, 23) + s[0]) & MASK)
        _advance(s)
    return out


def _starstar(state: list[int], n: int) -> list[int]:
    """xoshiro256** transcribed from Blackman & Vigna's reference C code."""
    s, out = list(state), []
    for _ in range(n):
        out.append((_rotl((s[1] * 5) & MASK, 7) * 9) & MASK)
        _advance(s)
    return out


def test_xoshiro_generators_match_reference_code() -> None:
    seed = np.random.SeedSequence(7).generate_state(4, np.uint64)
    ref = [int(v) for v in seed]
    assert [int(v) for v in _rng.draw_raw(seed.copy(), 50)] == _plusplus(ref, 50)
    assert [int(v) for v in _rng_candidates.draw_raw_ss(seed.copy(), 50)] == _starstar(ref, 50)


def test_ziggurat_tables_match_numpy_constants() -> None:
    # Entries of numpy's ziggurat_constants.h (ki_double, wi_double, fi_double), computed
    # there independently (the 254-step recursion leaves ~1e-14 relative differences).
    numpy_ki = {0: 0x000EF33D8025EF6A, 2: 0x000C08BE98FBC6A8, 3: 0x000DA354FABD8142}
    for i, v in numpy_ki.items():
        assert abs(int(_rng.ZIG_KI[i]) - v) <= 1e-13 * v, i
    assert _rng.ZIG_KI[1] == 0
    numpy_wi = {0: 8.68362706080130616677e-16, 254: 7.65893637080557275482e-16,
                255: 8.11384933765648418565e-16}
    for i, v in numpy_wi.items():
        assert _rng.ZIG_WI[i] == pytest.approx(v, rel=1e-13), i
    assert _rng.ZIG_FI[0] == 1.0
    assert _rng.ZIG_FI[255] == pytest.approx(np.exp(-0.5 * _rng.ZIG_R**2), rel=1e-15)


def _check_normal_law(z: np.ndarray) -> None:
    n = z.size
    assert abs(z.mean()) < N_SIGMA / np.sqrt(n)
    assert abs(z.var() - 1.0) < N_SIGMA * np.sqrt(2.0 / n)
    assert abs(stats.skew(z)) < N_SIGMA * np.sqrt(6.0 / n)
    assert abs(stats.kurtosis(z)) < N_SIGMA * np.sqrt(24.0 / n)
    assert stats.kstest(z, "norm").pvalue > 1e-4
    # 200 equiprobable bins: chi-square with 199 degrees of freedom
    counts = np.histogram(z, stats.norm.ppf(np.linspace(0, 1, 201)))[0]
    assert stats.chisquare(counts).pvalue > 1e-4
    # tails (beyond the ziggurat's base edge r = 3.654 the tail algorithm draws)
    for c in (1.0, _rng.ZIG_R, 4.5):
        p = 2 * stats.norm.sf(c)
        frac = np.mean(np.abs(z) > c)
        assert abs(frac - p) < N_SIGMA * np.sqrt(p * (1 - p) / n), (c, frac, p)


@pytest.fixture(scope="module")
def columns() -> np.ndarray:
    """(20,000, 64) normals of the kernels' generator: 64 path streams (seed contract)."""
    return _rng.draw_columns(np.ascontiguousarray(stream_states(2026, 64).T), 20_000)


def test_kernel_generator_follows_the_normal_law(columns: np.ndarray) -> None:
    _check_normal_law(columns.ravel())  # 1.28e6 draws


def test_box_muller_follows_the_normal_law() -> None:
    st = np.ascontiguousarray(stream_states(5, 64).T)
    z = _rng_candidates.draw_lanes_bm(st, 20_000).ravel()
    _check_normal_law(z)
    assert np.abs(z).max() < np.sqrt(-2 * np.log(2.0**-53))  # the stated bound 8.57


def test_box_muller_log_sin_cos_match_the_c_library() -> None:
    rng = np.random.default_rng(0)
    u = np.concatenate([[2.0**-53, 0.5, 1.0 - 2**-53, 1.0], rng.uniform(0, 1, 100_000),
                        2.0 ** rng.uniform(-53, 0, 100_000)])
    x = np.concatenate([[0.0, np.pi / 4], rng.uniform(0, np.pi / 4, 100_000)])
    lg, sn, cs = _rng_candidates.log_sincos(u, x)
    ref = np.log(u)
    assert np.all(np.abs(lg - ref) <= 2 * np.spacing(np.abs(ref)) + 1e-300)
    assert np.max(np.abs(sn - np.sin(x))) <= 2.3e-16
    assert np.max(np.abs(cs - np.cos(x))) <= 2.3e-16


_DRAWS = {"columns": (_rng.draw_columns, _rng.draw_normals),
          "bm": (_rng_candidates.draw_lanes_bm, _rng_candidates.draw_normals_bm),
          "inv": (_rng_candidates.draw_lanes_inv, _rng_candidates.draw_normals_inv)}


@pytest.mark.parametrize("kind", ["columns", "bm", "inv"])
def test_lanes_draw_each_streams_own_sequence(kind: str) -> None:
    """Every lane receives exactly its stream's scalar sequence (rare ziggurat branch
    included; inversion's tail pass included, over several 64-row blocks and a partial
    one), and its state advances as the scalar loop's does."""
    st = np.ascontiguousarray(stream_states(11, 24).T)
    n = 3001 if kind == "bm" else 3000  # an odd Box–Muller fill drops one member
    draw, one = _DRAWS[kind]
    lanes = st.copy()
    z = draw(lanes, n)
    for l in range(st.shape[1]):
        s = st[:, l].copy()
        np.testing.assert_array_equal(z[:, l], one(s, n))
        np.testing.assert_array_equal(lanes[:, l], s)
    if kind == "columns":
        assert np.sum(np.abs(z) > _rng.ZIG_R) > 0  # the tail branch ran


def test_inversion_matches_scipy_ndtri() -> None:
    """AS241 (PPND16) as transcribed, FMA Horner, against scipy.special.ndtri (Cephes, an
    independent implementation): relative error below 2e-15 from p = 2⁻⁵⁴ (the
    generator's smallest p) to ½, through the region edges (0.075; r = 5 at p = e⁻²⁵)."""
    rng = np.random.default_rng(1)
    edge = np.array([0.075, np.exp(-25.0)])
    p = np.concatenate([
        rng.uniform(0.0, 0.5, 200_000), 2.0 ** -rng.uniform(1, 54, 100_000),
        (np.arange(2000) + 0.5) * 2.0**-53, 0.5 - (np.arange(2000) + 0.5) * 2.0**-53,
        edge, np.nextafter(edge, 0), np.nextafter(edge, 1)])
    p = p[(p > 0) & (p < 0.5)]
    z = _rng_candidates.ppnd16(p)
    ref = special.ndtri(p)
    assert np.max(np.abs(z / ref - 1.0)) < 2e-15
    assert np.any(p < np.exp(-25.0)) and np.any((p < 0.075) & (p > np.exp(-25.0)))


def test_inversion_follows_the_normal_law() -> None:
    """The inversion generator's 1.28e6 draws from 64 path streams: moments, KS,
    chi-square and tails (with 3, 4, 5 sigma), neighbouring lanes uncorrelated."""
    z = _rng_candidates.draw_lanes_inv(np.ascontiguousarray(stream_states(2027, 64).T), 20_000)
    _check_normal_law(z.ravel())
    n = z.size
    for c in (3.0, 4.0, 5.0):
        p = 2 * stats.norm.sf(c)
        assert abs(np.mean(np.abs(z) > c) - p) < N_SIGMA * np.sqrt(p * (1 - p) / n) + 1 / n
    assert np.abs(z).max() < -special.ndtri(2.0**-54) + 1e-12  # the stated bound 8.29
    m = z.shape[0]
    for a, b in ((z[:, :-1], z[:, 1:]), (z[:-1, :-1], z[1:, 1:])):
        r = np.array([np.corrcoef(a[:, i], b[:, i])[0, 1] for i in range(a.shape[1])])
        assert np.all(np.abs(r) < N_SIGMA / np.sqrt(m))


def test_path_streams_are_independent(columns: np.ndarray) -> None:
    """Adjacent path streams (words 4p..4p+3 of one PCG64) are uncorrelated, at lag 0
    and lag 1, and a stream's successive draws too."""
    n = columns.shape[0]
    c = np.corrcoef(columns.T)
    assert np.all(np.abs(c[~np.eye(64, dtype=bool)]) < N_SIGMA / np.sqrt(n))
    lag = np.array([np.corrcoef(columns[:-1, i], columns[1:, (i + 1) % 64])[0, 1]
                    for i in range(64)])
    assert np.all(np.abs(lag) < N_SIGMA / np.sqrt(n))
    own = np.array([np.corrcoef(columns[:-1, i], columns[1:, i])[0, 1] for i in range(64)])
    assert np.all(np.abs(own) < N_SIGMA / np.sqrt(n))
    # and the squares (a dependence the linear correlation misses)
    sq = np.corrcoef((columns**2).T)
    assert np.all(np.abs(sq[~np.eye(64, dtype=bool)]) < N_SIGMA / np.sqrt(n / 2))


@pytest.mark.parametrize("scheme", ["em", "sra"])
def test_a_path_depends_only_on_seed_and_index(scheme: str) -> None:
    """The seed contract: the first 70 paths of 70 and of 200 (several lane groups and
    chunks, partial ones too) are the same numbers, bit for bit."""
    kw = {"params": PAPER_VEHICLE, "noise": PAPER_HIGH, "x0": PAPER_X0, "tau": np.zeros(6),
          "times": [0.05, 0.3], "dt": 0.01, "scheme": scheme, "seed": 9, "backend": "numba"}
    few = sample_paths(n_paths=70, **kw)
    many = sample_paths(n_paths=200, **kw)
    np.testing.assert_array_equal(few, many[:, :70])
    assert not np.array_equal(many[:, 0], many[:, 1])
