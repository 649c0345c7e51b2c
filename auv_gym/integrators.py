"""Integrators of the SDE dx = a(x, tau) dt + b dB (eq. 3), batched over paths.

Reference steps in plain numpy (this file's first part): one step of size ``dt`` for a
batch of states ``x`` of shape (N, 6), with ``tau`` broadcastable to (N, 6) and ``g`` the
diagonal of b (broadcastable to (N, 6), from :meth:`auv_gym.noise.NoiseModel.diag`),
held constant over the step.

Drivers (second part):

- :func:`simulate`: Monte Carlo mean and unbiased covariance at output times over
  ``n_paths`` paths, streamed chunk by chunk (no path is ever stored), with the fused
  numba kernel (``backend="numba"``, both cores, random numbers drawn in the kernel) or
  the reference numpy steps (``backend="numpy"``).
- :func:`sample_paths`: the same paths (same random stream as :func:`simulate` for the
  same seed, backend and ``n_paths``), returned at the output times, for figures.
- :func:`propagate`: advance a given batch of states over a duration with numpy and a
  caller's Generator (particle filters, environments).

Time grid: from one output time to the next the driver takes ``dt`` steps and one last
shorter step that lands on the output time exactly; an output time equal to the previous
one takes no step. Both schemes hold tau (hence b) constant over a step, which is exact
here because tau is constant.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from auv_gym import validation as V
from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, drift
from auv_gym.noise import NoiseModel


def em_step(
    x: Array, tau: Array, g: Array, dt: float, dW: Array, params: VehicleParams
) -> Array:
    """One Euler–Maruyama step: x + a(x, tau) dt + g ⊙ dW (strong order 1.0 here).

    Args:
        dW: Brownian increments over the step, shape like x, each N(0, dt).
    """
    return x + drift(x, tau, params) * dt + g * dW


def sra1_step(
    x: Array, tau: Array, g: Array, dt: float, dW: Array, dI10: Array,
    params: VehicleParams,
) -> Array:
    """One step of Rößler's SRA1 (strong order 1.5 for additive noise).

    Rößler, "Runge–Kutta methods for the strong approximation of solutions of stochastic
    differential equations", SIAM J. Numer. Anal. 48 (2010), tableau SRA1:
    c0 = (0, 3/4), A0 = [[0, 0], [3/4, 0]], B0 = [[0, 0], [3/2, 0]], α = (1/3, 2/3),
    β1 = (1, 0), β2 = (-1, 1). With b constant over the step the β-terms reduce to g ⊙ ΔW:

        H2    = x + ¾ a(x) dt + (3/2) g ⊙ I10 / dt
        x_new = x + (⅓ a(x) + ⅔ a(H2)) dt + g ⊙ ΔW

    Args:
        dW: Brownian increments ΔW = ∫ dW, each N(0, dt).
        dI10: the iterated integrals I10 = ∫_t^{t+dt} (W_s - W_t) ds, jointly Gaussian
            with dW: Var = dt³/3, Cov(ΔW, I10) = dt²/2. From two independent standard
            normals ξ, ζ: ΔW = √dt ξ, I10 = ½ dt^{3/2} (ξ + ζ/√3).
    """
    a1 = drift(x, tau, params)
    h2 = x + 0.75 * dt * a1 + 1.5 * g * dI10 / dt
    a2 = drift(h2, tau, params)
    return x + dt * (a1 / 3.0 + 2.0 * a2 / 3.0) + g * dW


def brownian_increments(
    rng: np.random.Generator, shape: tuple[int, ...], dt: float
) -> tuple[Array, Array]:
    """Draw (ΔW, I10) for one step of size ``dt``, each of ``shape`` (see sra1_step)."""
    xi = rng.standard_normal(shape)
    zeta = rng.standard_normal(shape)
    sq = np.sqrt(dt)
    return sq * xi, 0.5 * dt * sq * (xi + zeta / np.sqrt(3.0))


# --------------------------------------------------------------------------------------
# Drivers
# --------------------------------------------------------------------------------------

SCHEMES = ("em", "sra")
BACKENDS = ("numba", "numpy")
#: Paths per chunk of the numba kernel (its unit of parallel work and of the ordered
#: merge of statistics); each path has its own generator, so results depend on (seed,
#: n_paths), never on threads.
NUMBA_CHUNK = 128
#: Paths per chunk of the numpy backend (one vectorized step covers a whole chunk).
NUMPY_CHUNK = 8192
#: Per-call budget for the numba kernel's per-chunk statistics (bytes).
_BLOCK_BYTES = 64 * 2**20
#: Relative tolerance under which an interval counts as a whole number of steps.
_GRID_TOL = 1e-9


@dataclass(frozen=True)
class SimulationResult:
    """Monte Carlo statistics at the output times.

    Attributes:
        times: output times (T,), s.
        mean: empirical mean over the paths (T, 6).
        cov: unbiased empirical covariance over the paths (divisor n_paths - 1), (T, 6, 6).
        paths: number of paths.
        dt: the integration step.
        scheme: ``"em"`` or ``"sra"``.
        backend: ``"numba"`` or ``"numpy"``.
        seed: the entropy the random stream was drawn from (pass it back as ``seed`` to
            reproduce the result exactly; with ``seed=None`` it is fresh entropy).
    """

    times: Array
    mean: Array
    cov: Array
    paths: int
    dt: float
    scheme: str
    backend: str
    seed: int


def _check_int(name: str, value: object, minimum: int) -> int:
    return V.integer(name, value, minimum)


def _check_dt(dt: object) -> float:
    return V.positive("dt", dt)


def check_times(times: npt.ArrayLike) -> Array:
    """Output times as a 1-D float64 array: finite, >= 0, non-decreasing (a scalar is one
    time); ValueError naming ``times`` otherwise. Shared by the SDE drivers and the moment
    predictor."""
    return V.times("times", times)


def _check_x0(x0: npt.ArrayLike, n_paths: int) -> Array:
    x = V.array("x0", x0, finite=False)
    if x.shape == (STATE_DIM,):
        x = x.reshape(1, STATE_DIM)
    elif x.shape != (n_paths, STATE_DIM):
        raise ValueError(f"x0 must have shape (6,) or (n_paths, 6) = ({n_paths}, 6), "
                         f"got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 must be finite")
    return np.ascontiguousarray(x)


def _entropy(seed: object) -> int:
    if seed is None:
        return int(np.random.SeedSequence().entropy)  # type: ignore[arg-type]
    return _check_int("seed", seed, 0)


def _noise_diag(noise: NoiseModel, tau: Array, params: VehicleParams) -> Array:
    if not hasattr(noise, "diag"):
        raise ValueError(f"noise must be an auv_gym.noise model, got {noise!r}")
    g = np.asarray(noise.diag(tau, params), dtype=np.float64)
    if g.shape != (STATE_DIM,) or not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ValueError(f"noise.diag(tau, params) must be 6 finite numbers >= 0, got {g}")
    return g


def step_schedule(times: Array, dt: float) -> tuple[npt.NDArray[np.int64], Array]:
    """Steps from one output time to the next (starting at t = 0).

    Returns:
        (nsteps, hlast): interval k (from times[k-1], or 0, to times[k]) is nsteps[k]
        steps, nsteps[k] - 1 of ``dt`` and a last one of hlast[k] in (0, dt] that lands
        on times[k]; an interval of length 0 has nsteps[k] = 0.

    Raises:
        ValueError: naming ``dt``, when the steps would number more than
            :data:`auv_gym.validation.MAX_STEPS` in all (an int64 count would overflow, or
            a step below float64 resolution would round to no step at all).
    """
    starts = np.concatenate([[0.0], times[:-1]])
    lengths = times - starts
    with np.errstate(over="ignore", invalid="ignore"):
        ratio = lengths / dt
    total = float(np.sum(ratio)) if ratio.size else 0.0
    if not math.isfinite(total) or total > V.MAX_STEPS:
        raise ValueError(
            f"dt = {dt:g} s up to t = {float(times[-1]):g} s means {total:.3g} steps per "
            f"path, more than the {V.MAX_STEPS:.0e} any run can take (a step count that "
            "large overflows or never ends); use a larger dt or shorter times")
    nsteps = np.ceil(ratio - _GRID_TOL).astype(np.int64)
    nsteps = np.maximum(nsteps, 0)
    hlast = np.where(nsteps > 0, lengths - (nsteps - 1) * dt, 0.0)
    return nsteps, hlast


@dataclass(frozen=True)
class _Problem:
    x0: Array  # (1, 6) or (n, 6)
    tau: Array
    g: Array
    times: Array
    nsteps: npt.NDArray[np.int64]
    hlast: Array
    n_paths: int
    dt: float
    scheme: str
    backend: str
    entropy: int
    params: VehicleParams


def _problem(params: VehicleParams, noise: NoiseModel, x0: npt.ArrayLike, tau: npt.ArrayLike,
             times: npt.ArrayLike, n_paths: object, dt: object, scheme: object, seed: object,
             backend: object, min_paths: int) -> _Problem:
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {params!r}")
    n = _check_int("n_paths", n_paths, min_paths)
    step = _check_dt(dt)
    sch = V.choice("scheme", scheme, SCHEMES)
    be = V.choice("backend", backend, BACKENDS)
    t = check_times(times)
    tau_arr = V.vec6("tau", tau)
    x = _check_x0(x0, n)
    g = _noise_diag(noise, tau_arr, params)
    nsteps, hlast = step_schedule(t, step)
    check_fits(estimate_work(t, step, n, sch, be, record=min_paths == 1))
    check_stable(params, x, tau_arr, g, t, step, sch)
    return _Problem(x, tau_arr, g, t, nsteps, hlast, n, step, sch, be, _entropy(seed), params)


# --------------------------------------------------------------------------------------
# Refusing before running: work, memory, stability
# --------------------------------------------------------------------------------------
#: Path-steps per second used for time estimates: about half of what the fast path makes
#: on 2 cores here (1.0e8 EM, 0.5e8 SRA1; numpy about a tenth), so estimates err long.
RATES = {("numba", "em"): 5e7, ("numba", "sra"): 2.5e7,
         ("numpy", "em"): 5e6, ("numpy", "sra"): 2.5e6}
#: Path-steps per numba kernel call (about 0.1-0.3 s): the granularity at which a run
#: checks for Ctrl-C and moves its progress bar.
WORK_PER_CALL = 2**24
#: log of the largest inflation of E|v|² a step may cause over a run before the run is
#: refused as numerically unstable (a factor 10), and before it is warned about (1.5).
UNSTABLE_LOG_GROWTH = math.log(10.0)
WARN_LOG_GROWTH = math.log(1.5)


class NumericalWarning(UserWarning):
    """A run that is allowed but whose discretization error is large (the limit is said)."""


class UnstableStepError(FloatingPointError):
    """A step too large for the state's rates: refused before running (names dt)."""


class TooLargeError(ValueError):
    """A request that cannot fit in memory: refused before running, with the estimate."""


@dataclass(frozen=True)
class WorkEstimate:
    """What a run will cost, estimated before it starts.

    Attributes:
        steps: integration steps per path.
        path_steps: steps times paths.
        memory_bytes: peak memory of the driver's arrays (not counting the interpreter).
        seconds: expected wall time at :data:`RATES` (conservative).
    """

    steps: int
    path_steps: int
    memory_bytes: int
    seconds: float

    def describe(self) -> str:
        return (f"{self.path_steps:.3g} path-steps, about {_duration(self.seconds)} and "
                f"{_size(self.memory_bytes)} of memory")


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def _duration(sec: float) -> str:
    for unit, length in (("years", 3.15576e7), ("days", 86400.0), ("h", 3600.0),
                         ("min", 60.0)):
        if sec >= length:
            return f"{sec / length:.3g} {unit}"
    return f"{sec:.2g} s"


def available_memory() -> int:
    """Bytes of memory available to a new allocation (MemAvailable on Linux, else the
    physical memory)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 2**62


def _numba_block(n_chunks: int, T: int, steps: int, threads: int) -> int:
    """Chunks per kernel call: about :data:`WORK_PER_CALL` path-steps (so Ctrl-C and the
    progress bar act several times a second), a multiple of the thread count, within the
    statistics budget :data:`_BLOCK_BYTES`. The split never changes the numbers."""
    per_chunk_bytes = T * (6 + 6 + 36) * 8
    by_memory = max(1, _BLOCK_BYTES // per_chunk_bytes)
    by_work = max(1, WORK_PER_CALL // max(1, NUMBA_CHUNK * steps))
    block = max(threads, by_work)
    block = -(-block // threads) * threads
    return max(1, min(n_chunks, block, by_memory))


def estimate_work(times: npt.ArrayLike, dt: float, n_paths: int, scheme: str = "em",
                  backend: str = "numba", record: bool = False) -> WorkEstimate:
    """Steps, memory and time a :func:`simulate` (``record=False``) or
    :func:`sample_paths` (``record=True``) run will take, before running it."""
    t = check_times(times)
    nsteps, _ = step_schedule(t, V.positive("dt", dt))
    steps = int(nsteps.sum())
    n = V.integer("n_paths", n_paths, 1)
    T = t.size
    stats = T * (6 + 36) * 8 * 2
    if backend == "numba":
        n_chunks = -(-n // NUMBA_CHUNK)
        block = _numba_block(n_chunks, T, steps, 2)
        work = block * (T * (6 + 6 + 36) * 8 + 4 * 8)
    else:
        work = NUMPY_CHUNK * STATE_DIM * 8 * 6
    memory = stats + work + (T * n * STATE_DIM * 8 if record else 0)
    return WorkEstimate(steps=steps, path_steps=steps * n, memory_bytes=int(memory),
                        seconds=steps * n / RATES[(backend, scheme)])


def check_fits(est: WorkEstimate, what: str = "n_paths") -> None:
    """Refuse (TooLargeError naming ``what``) a run whose arrays exceed the memory
    available now."""
    avail = available_memory()
    if est.memory_bytes > avail:
        raise TooLargeError(f"{what}: the run would need {_size(est.memory_bytes)} of memory, "
                            f"more than the {_size(avail)} available ({est.describe()})")


def max_rate(params: VehicleParams, x0: Array, tau: Array, g: Array, t_end: float) -> float:
    """An upper bound on |ω| over [0, t_end] for the paths (rad/s).

    Noise-free and force-free, |Iω| is conserved (SPEC §1), so |ω| ≤ |Iω(0)| / min I;
    moments add at most |τ_rot| t to |Iω|, and the noise, with high probability, at most
    4 |I g_ω| √t.
    """
    inertia = params.inertia
    w0 = np.max(np.linalg.norm(x0[:, 3:] * inertia, axis=1))
    push = np.linalg.norm(tau[3:]) * t_end + 4.0 * np.linalg.norm(g[3:] * inertia) * \
        math.sqrt(t_end)
    return float((w0 + push) / np.min(inertia))


def log_growth(scheme: str, dt: float, omega: float, t_end: float) -> float:
    """log of the spurious growth of E|v|² a scheme causes over ``t_end`` at rate ω.

    The linear velocities rotate at rate |ω| (dv = -ω × v dt); one step multiplies the
    rotating part of |v|² by |R(i ω dt)|², R the scheme's stability function: for
    Euler–Maruyama 1 + (ω dt)², for SRA1 (drift stages of a 2-stage order-2 Runge–Kutta)
    1 + (ω dt)⁴/4. Over t_end/dt steps the log of the growth is therefore
    t_end dt ω² (EM) or t_end dt³ ω⁴ / 4 (SRA1).
    """
    z = omega * dt
    per_step = math.log1p(z * z) if scheme == "em" else math.log1p(z**4 / 4.0)
    return per_step * t_end / dt


def check_stable(params: VehicleParams, x0: Array, tau: Array, g: Array, times: Array,
                 dt: float, scheme: str) -> None:
    """Refuse (:class:`UnstableStepError`) a step that inflates E|v|² more than 10-fold
    over the run, and warn (:class:`NumericalWarning`) beyond 1.5-fold; both name the
    largest step within the limit (:func:`log_growth`, :func:`max_rate`)."""
    t_end = float(times[-1])
    if t_end <= 0:
        return
    omega = max_rate(params, x0, tau, g, t_end)
    lg = log_growth(scheme, min(dt, t_end), omega, t_end)
    if lg <= WARN_LOG_GROWTH:
        return
    name = "Euler–Maruyama" if scheme == "em" else "SRA1"

    def limit(target: float) -> float:
        if scheme == "em":
            return target / (t_end * omega**2)
        return (4.0 * target / (t_end * omega**4)) ** (1.0 / 3.0)

    factor = f"{math.exp(min(lg, 700.0)):.3g}" if lg < 700 else f"e^{lg:.3g}"
    msg = (f"dt = {dt:g} s is too large for |ω| up to {omega:.3g} rad/s over {t_end:g} s: "
           f"{name} would inflate E|v|² about {factor}-fold (dt·|ω| = {dt * omega:.3g})")
    if lg > UNSTABLE_LOG_GROWTH:
        raise UnstableStepError(f"{msg}; use dt <= {limit(UNSTABLE_LOG_GROWTH):.3g} s "
                                f"(<= {limit(WARN_LOG_GROWTH):.3g} s for under 1.5-fold)"
                                + ("" if scheme == "sra" else " or --scheme sra"))
    warnings.warn(f"{msg}; dt <= {limit(WARN_LOG_GROWTH):.3g} s keeps it under 1.5-fold",
                  NumericalWarning, stacklevel=4)


def _progress_bar(enabled: bool, total: int, desc: str):  # type: ignore[no-untyped-def]
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="path", file=sys.stderr, leave=False)


def stream_states(entropy: int, n: int, first: int = 0) -> npt.NDArray[np.uint64]:
    """xoshiro256++ states of the numba kernel's paths ``first .. first + n - 1``,
    (n, 4) uint64 (the seed contract of :mod:`auv_gym._rng`).

    Path p's state is words 4p .. 4p+3 of PCG64(SeedSequence(entropy)): a random 256-bit
    point of xoshiro's period 2²⁵⁶ - 1 per path (streams of any practical length cannot
    overlap), a function of (entropy, p) only, so a path does not change when n_paths
    grows or the thread count changes. ``first`` jumps ahead with PCG64's ``advance``
    (exactly as if the words before had been drawn), so a run needs the states of one
    block at a time.
    """
    bitgen = np.random.PCG64(np.random.SeedSequence(entropy))
    if first:
        bitgen.advance(4 * first)
    raw = bitgen.random_raw(4 * n)
    states = np.ascontiguousarray(raw.reshape(n, 4), dtype=np.uint64)
    states[np.all(states == 0, axis=1), 0] = 1  # the one forbidden state (p = 2⁻²⁵⁶)
    return states


def _run_numba(pb: _Problem, record: bool, progress: bool) -> tuple[Array, Array, Array]:
    """Fused kernel over blocks of chunks; returns (mean, m2, out)."""
    import numba

    from auv_gym import _kernels

    T = pb.times.size
    n_chunks = -(-pb.n_paths // NUMBA_CHUNK)
    block = _numba_block(n_chunks, T, int(pb.nsteps.sum()), numba.get_num_threads())
    if progress:
        block = min(block, max(8 * numba.get_num_threads(), -(-n_chunks // 100)))
    u = np.ascontiguousarray(pb.tau * pb.params.input_scale)
    c = np.ascontiguousarray(pb.params.inertia_terms)
    g = np.ascontiguousarray(pb.g)
    out = np.zeros((T, pb.n_paths, STATE_DIM) if record else (0, 0, STATE_DIM))
    count = np.zeros(1, dtype=np.int64)
    mean = np.zeros((T, STATE_DIM))
    m2 = np.zeros((T, STATE_DIM, STATE_DIM))
    scheme = _kernels.EM if pb.scheme == "em" else _kernels.SRA
    bar = _progress_bar(progress, pb.n_paths, f"simulate ({pb.scheme}, numba)")
    try:
        for c0 in range(0, n_chunks, block):
            c1 = min(c0 + block, n_chunks)
            p0, p1 = c0 * NUMBA_CHUNK, min(c1 * NUMBA_CHUNK, pb.n_paths)
            states = stream_states(pb.entropy, p1 - p0, p0)
            _kernels.run_chunks(pb.x0, u, c, g, pb.nsteps, pb.hlast, pb.dt, scheme,
                                states, c0, NUMBA_CHUNK, pb.n_paths, record, out, count,
                                mean, m2)
            if bar is not None:
                bar.update(min(c1 * NUMBA_CHUNK, pb.n_paths) - min(c0 * NUMBA_CHUNK,
                                                                    pb.n_paths))
    finally:
        if bar is not None:
            bar.close()
    return mean, m2, out


def _run_numpy(pb: _Problem, record: bool, progress: bool) -> tuple[Array, Array, Array]:
    """Reference steps (em_step / sra1_step) vectorized over chunks; (mean, m2, out)."""
    T = pb.times.size
    out = np.zeros((T, pb.n_paths, STATE_DIM) if record else (0, 0, STATE_DIM))
    mean = np.zeros((T, STATE_DIM))
    m2 = np.zeros((T, STATE_DIM, STATE_DIM))
    na = 0
    bar = _progress_bar(progress, pb.n_paths, f"simulate ({pb.scheme}, numpy)")
    try:
        for ci, p0 in enumerate(range(0, pb.n_paths, NUMPY_CHUNK)):
            mb, m2b, xs = numpy_chunk(pb, ci, record)
            nb = xs.shape[1] if record else min(NUMPY_CHUNK, pb.n_paths - p0)
            if record:
                out[:, p0:p0 + nb] = xs
            na = merge_chunk(na, mean, m2, nb, mb, m2b)
            if bar is not None:
                bar.update(nb)
    finally:
        if bar is not None:
            bar.close()
    return mean, m2, out


def numpy_chunk(pb: _Problem, ci: int, record: bool) -> tuple[Array, Array, Array]:
    """Chunk ``ci`` of the numpy backend, from (seed, ci) alone: its mean (T, 6), centred
    second moment (T, 6, 6) and, if ``record``, its states (T, n_c, 6). The local run and
    the distributed one (:mod:`auv_gym.mc_distributed`) both compute chunks here."""
    T = pb.times.size
    p0 = ci * NUMPY_CHUNK
    p1 = min(p0 + NUMPY_CHUNK, pb.n_paths)
    nb = p1 - p0
    rng = np.random.Generator(
        np.random.PCG64(np.random.SeedSequence(pb.entropy, spawn_key=(ci,))))
    x = np.array(np.broadcast_to(pb.x0 if pb.x0.shape[0] == 1 else pb.x0[p0:p1],
                                 (nb, STATE_DIM)))
    mb = np.zeros((T, STATE_DIM))
    m2b = np.zeros((T, STATE_DIM, STATE_DIM))
    out = np.zeros((T, nb, STATE_DIM) if record else (0, 0, STATE_DIM))
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(T):
            x = _advance_numpy(x, pb.tau, pb.g, int(pb.nsteps[k]), pb.dt,
                               float(pb.hlast[k]), pb.params, rng, pb.scheme)
            if record:
                out[k] = x
            d = x - x[0]
            s1 = d.sum(axis=0)
            mb[k] = x[0] + s1 / nb
            m2b[k] = d.T @ d - np.outer(s1, s1) / nb
    return mb, m2b, out


def merge_chunk(na: int, mean: Array, m2: Array, nb: int, mb: Array, m2b: Array) -> int:
    """Merge one chunk (nb, mb, m2b) into the running (na, mean, m2), in place, in chunk
    order (Chan, Golub & LeVeque 1979's pairwise update); returns na + nb."""
    ntot = na + nb
    delta = mb - mean
    mean[...] = mean + delta * nb / ntot
    m2[...] = m2 + m2b + delta[:, :, None] * delta[:, None, :] * (na * nb / ntot)
    return ntot


def _advance_numpy(x: Array, tau: Array, g: Array, n: int, dt: float, hlast: float,
                   params: VehicleParams, rng: np.random.Generator, scheme: str) -> Array:
    """n steps: n-1 of dt, then one of hlast, with the reference numpy steps."""
    for j in range(n):
        h = dt if j < n - 1 else hlast
        if scheme == "em":
            dW = np.sqrt(h) * rng.standard_normal(x.shape)
            x = em_step(x, tau, g, h, dW, params)
        else:
            dW, dI10 = brownian_increments(rng, x.shape, h)
            x = sra1_step(x, tau, g, h, dW, dI10, params)
    return x


def _run(pb: _Problem, record: bool, progress: bool, executor: object = "local",
         ) -> tuple[Array, Array, Array]:
    from auv_gym import executors

    if executors.resolve(executor) is executors.LOCAL:
        runner = _run_numba if pb.backend == "numba" else _run_numpy
        mean, m2, out = runner(pb, record, progress)
    else:
        from auv_gym import mc_distributed

        mean, m2, out = mc_distributed.run(pb, record, progress, executor)
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(m2))):
        raise FloatingPointError(
            f"the simulation diverged (non-finite states) with dt = {pb.dt}; "
            "reduce dt or the size of x0 / tau")
    return mean, m2, out


def simulate(
    params: VehicleParams,
    noise: NoiseModel,
    x0: npt.ArrayLike,
    tau: npt.ArrayLike,
    times: Sequence[float] | npt.ArrayLike,
    n_paths: int,
    dt: float = 0.01,
    scheme: str = "em",
    seed: int | None = None,
    backend: str = "numba",
    progress: bool = False,
    executor: object = "local",
) -> SimulationResult:
    """Monte Carlo mean and covariance of the SDE (eq. 3) at the output times.

    Statistics are streamed: each chunk of paths keeps the sums of x - s and
    (x - s)(x - s)ᵀ in float64, shifted by the chunk's first path s (variances here are
    ~1e-7 around means ~0.05: unshifted E[x²] - E[x]² would lose most digits), and chunks
    are merged in a fixed order with Chan et al.'s pairwise update. Memory is
    O(T · n_chunks_per_block), never O(n_paths · steps).

    Args:
        params: the vehicle.
        noise: an :mod:`auv_gym.noise` model; ``noise.diag(tau, params)`` is b's diagonal
            (constant, since tau is constant, so both schemes apply to either model).
        x0: initial state (6,), shared by all paths, or one per path (n_paths, 6).
        tau: constant forces and moments (6,).
        times: output times, s: finite, >= 0, non-decreasing (need not be multiples of
            dt; 0 gives the initial distribution).
        n_paths: number of paths, >= 2 (the unbiased covariance needs two).
        dt: integration step, s, > 0.
        scheme: ``"em"`` (Euler–Maruyama, strong order 1 for this additive noise) or
            ``"sra"`` (Rößler SRA1, strong order 1.5, weak bias O(dt²)).
        seed: integer >= 0 for a reproducible stream, or None for fresh entropy.
        backend: ``"numba"`` (fused parallel kernel) or ``"numpy"`` (reference steps).
            The two use different generators: same statistics, not the same numbers.
        progress: show a tqdm bar on stderr.
        executor: where the chunks run (:mod:`auv_gym.executors`): ``"local"``, a
            ``concurrent.futures.Executor`` or Ray; the result is bitwise the same
            (:mod:`auv_gym.mc_distributed`).

    Returns:
        A :class:`SimulationResult`.

    Raises:
        ValueError: bad input, naming the parameter.
        FloatingPointError: the paths became non-finite (dt far too large).
    """
    pb = _problem(params, noise, x0, tau, times, n_paths, dt, scheme, seed, backend, 2)
    mean, m2, _ = _run(pb, record=False, progress=progress, executor=executor)
    cov = m2 / (pb.n_paths - 1)
    cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    return SimulationResult(times=pb.times, mean=mean, cov=cov, paths=pb.n_paths, dt=pb.dt,
                            scheme=pb.scheme, backend=pb.backend, seed=pb.entropy)


def sample_paths(
    params: VehicleParams,
    noise: NoiseModel,
    x0: npt.ArrayLike,
    tau: npt.ArrayLike,
    times: Sequence[float] | npt.ArrayLike,
    n_paths: int,
    dt: float = 0.01,
    scheme: str = "em",
    seed: int | None = None,
    backend: str = "numba",
    executor: object = "local",
) -> Array:
    """States of ``n_paths`` sample paths at the output times, shape (T, n_paths, 6).

    For the same arguments (and an integer seed) these are exactly the paths whose
    statistics :func:`simulate` returns. Memory is T · n_paths · 48 bytes: meant for a
    few paths (figures, tests). Arguments as in :func:`simulate`; ``n_paths`` >= 1.
    """
    pb = _problem(params, noise, x0, tau, times, n_paths, dt, scheme, seed, backend, 1)
    _, _, out = _run(pb, record=True, progress=False, executor=executor)
    if not np.all(np.isfinite(out)):
        raise FloatingPointError(f"the simulation diverged (non-finite states) with dt = "
                                 f"{pb.dt}; reduce dt or the size of x0 / tau")
    return out


def propagate(
    x: npt.ArrayLike,
    tau: npt.ArrayLike,
    g: npt.ArrayLike,
    duration: float,
    dt: float,
    params: VehicleParams,
    rng: np.random.Generator,
    scheme: str = "em",
) -> Array:
    """Advance a batch of given states over ``duration`` with the numpy steps.

    ``dt`` steps and a last shorter one that ends at ``duration`` exactly; tau and g are
    held constant (as everywhere in this module).

    Args:
        x: states (N, 6) (any leading batch shape works).
        tau: forces and moments, broadcastable to x.
        g: diagonal of b, broadcastable to x (e.g. ``noise.diag(tau, params)``).
        duration: time to advance, s, >= 0 (0 returns a copy).
        dt: maximum step, s, > 0.
        params: the vehicle.
        rng: numpy Generator supplying the Brownian increments.
        scheme: ``"em"`` or ``"sra"``.

    Returns:
        The new states, shape broadcast(x, tau, g).

    Raises:
        ValueError: bad input, naming the parameter.
        FloatingPointError: the states became non-finite (dt far too large).
    """
    xs = V.states("x", x)
    length = V.positive("duration", duration, strict=False)
    step = _check_dt(dt)
    sch = V.choice("scheme", scheme, SCHEMES)
    if not isinstance(rng, np.random.Generator):
        raise V.InputTypeError(f"rng must be a numpy Generator, got {rng!r}")
    tau_a = V.array("tau", tau)
    g_a = V.array("g", g)
    try:
        shape = np.broadcast_shapes(xs.shape, tau_a.shape, g_a.shape)
    except ValueError:
        raise ValueError(f"tau {tau_a.shape} and g {g_a.shape} must broadcast to x "
                         f"{xs.shape}") from None
    xs = np.array(np.broadcast_to(xs, shape))
    (n,), (hlast,) = step_schedule(np.array([length]), step)
    with np.errstate(over="ignore", invalid="ignore"):
        out = _advance_numpy(xs, tau_a, g_a, int(n), step, float(hlast), params, rng, sch)
    if not np.all(np.isfinite(out)):
        raise FloatingPointError(f"propagate diverged (non-finite states) with dt = {step}; "
                                 "reduce dt or the size of x / tau")
    return out
