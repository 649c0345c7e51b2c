"""The Monte Carlo driver on an executor (:mod:`auv_gym.executors`): bitwise the local run.

:func:`auv_gym.integrators.simulate` and :func:`~auv_gym.integrators.sample_paths` come
here when given an executor other than ``"local"``. The local run integrates chunks of
paths, each from its own generator states (functions of the seed and the chunk's paths
only: :func:`auv_gym.integrators.stream_states` for numba, one stream per path;
``SeedSequence(seed, spawn_key=(c,))`` for numpy), and merges each chunk's mean and
centred second moment into the running statistics in chunk order (Chan, Golub &
LeVeque's pairwise update). Here:

- a *unit* is a range of whole chunks; :func:`unit_stats` computes, for each chunk of the
  unit, the same per-chunk statistics the local run computes (the same kernel, or the same
  numpy steps), from (seed, chunk index) alone; units go to the executor;
- the driver merges the chunks in chunk order with the same update and the same floating-
  point operations as the local run (:func:`merge_chunk`).

So the result is bitwise that of the local run, whatever the number of workers, the unit
size, or the order in which units finish; a unit that is retried (a killed worker)
returns the same numbers. With numba, a chunk's mean comes out of the kernel as
``(m·n)/n``, which is m exactly for n a power of two (:data:`NUMBA_CHUNK` = 128); the one
chunk of another size, the last, is integrated by the driver inside the kernel's own
update, on the running statistics.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.integrators import (
    NUMBA_CHUNK,
    NUMPY_CHUNK,
    _Problem,
    _progress_bar,
    merge_chunk,
    numpy_chunk,
    stream_states,
)

#: Units per worker aimed at (load balance against per-task overhead).
UNITS_PER_WORKER = 4
#: Most path-steps per unit: about 1-2 s for one thread, so that a driver scheduling a
#: few hundred tasks a second keeps a hundred workers busy (scripts/bench_scaling.py).
UNIT_WORK = 2**26


def _kernel_args(pb: _Problem) -> tuple[Array, Array, Array, int]:
    from auv_gym import _kernels

    u = np.ascontiguousarray(pb.tau * pb.params.input_scale)
    c = np.ascontiguousarray(pb.params.inertia_terms)
    scheme = _kernels.EM if pb.scheme == "em" else _kernels.SRA
    return u, c, np.ascontiguousarray(pb.g), scheme


def _numba_chunk(pb: _Problem, ci: int, record: bool, count: Any, mean: Array, m2: Array,
                 ) -> Array:
    """Integrate chunk ``ci`` with the kernel of the local run, merging it into
    (count, mean, m2) in place; returns its recorded states (T, n_c, 6) or an empty array.

    The chunk is run as a problem of its own: its generator state, its x0 rows, paths
    0 .. n_c - 1 standing for ci·NUMBA_CHUNK + 0 .. n_c - 1."""
    from auv_gym import _kernels

    p0 = ci * NUMBA_CHUNK
    p1 = min(p0 + NUMBA_CHUNK, pb.n_paths)
    x0 = pb.x0 if pb.x0.shape[0] == 1 else np.ascontiguousarray(pb.x0[p0:p1])
    T = pb.times.size
    out = np.zeros((T, p1 - p0, STATE_DIM) if record else (0, 0, STATE_DIM))
    u, c, g, scheme = _kernel_args(pb)
    _kernels.run_chunks(x0, u, c, g, pb.nsteps, pb.hlast, pb.dt, scheme,
                        stream_states(pb.entropy, p1 - p0, p0), 0, NUMBA_CHUNK, p1 - p0,
                        record, out, count, mean, m2)
    return out


def unit_stats(shared: tuple[_Problem, bool], unit: tuple[int, int]) -> list[Any]:
    """Per-chunk statistics of chunks ``unit[0] .. unit[1] - 1``: a list of
    (n_c, mean (T, 6), m2 (T, 6, 6), states) — a pure function of (problem, chunk
    indices), the task the executor runs."""
    pb, record = shared
    # Ray hands arrays over read-only (zero-copy from its object store); numba would
    # compile a second, read-only signature of the kernel (a minute), so copy them.
    pb = dataclasses.replace(pb, **{f.name: np.array(getattr(pb, f.name)) for f in
                                    dataclasses.fields(pb) if isinstance(getattr(pb, f.name),
                                                                         np.ndarray)})
    T = pb.times.size
    res = []
    for ci in range(*unit):
        if pb.backend == "numba":
            count = np.zeros(1, dtype=np.int64)
            mean = np.zeros((T, STATE_DIM))
            m2 = np.zeros((T, STATE_DIM, STATE_DIM))
            out = _numba_chunk(pb, ci, record, count, mean, m2)
            res.append((int(count[0]), mean, m2, out))
        else:
            mb, m2b, out = numpy_chunk(pb, ci, record)
            res.append((_chunk_paths(pb, ci), mb, m2b, out))
    return res


def _chunk_size(pb: _Problem) -> int:
    return NUMBA_CHUNK if pb.backend == "numba" else NUMPY_CHUNK


def _chunk_paths(pb: _Problem, ci: int) -> int:
    size = _chunk_size(pb)
    return min(size, pb.n_paths - ci * size)


def plan_units(n_chunks: int, steps: int, workers: int) -> list[tuple[int, int]]:
    """Ranges of chunks, each :data:`UNIT_WORK` path-steps at most and
    :data:`UNITS_PER_WORKER` per worker at least. Any split gives the same numbers; this
    one only trades per-task overhead against load balance."""
    if n_chunks <= 0:
        return []
    by_work = max(1, UNIT_WORK // max(1, NUMBA_CHUNK * steps))
    by_balance = max(1, math.ceil(n_chunks / (UNITS_PER_WORKER * max(1, workers))))
    k = min(by_work, by_balance)
    return [(c, min(c + k, n_chunks)) for c in range(0, n_chunks, k)]


def run(pb: _Problem, record: bool, progress: bool, executor: object,
        ) -> tuple[Array, Array, Array]:
    """(mean, m2, out) of the problem, computed unit by unit on ``executor`` and merged
    in chunk order: bitwise :func:`auv_gym.integrators._run` with the local executor."""
    from auv_gym import executors

    runner = executors.resolve(executor)
    size = _chunk_size(pb)
    n_chunks = -(-pb.n_paths // size)
    # numba: the last chunk, when not a power of two, is merged inside the kernel on the
    # driver (see the module docstring).
    last_n = pb.n_paths - (n_chunks - 1) * size
    on_driver = pb.backend == "numba" and last_n & (last_n - 1) != 0
    remote = n_chunks - 1 if on_driver else n_chunks
    T = pb.times.size
    out = np.zeros((T, pb.n_paths, STATE_DIM) if record else (0, 0, STATE_DIM))
    mean = np.zeros((T, STATE_DIM))
    m2 = np.zeros((T, STATE_DIM, STATE_DIM))
    na = 0
    if pb.backend == "numba":
        units = plan_units(remote, int(pb.nsteps.sum()), runner.workers)
    else:  # a numpy chunk (8192 paths) is a task of its own
        units = [(c, c + 1) for c in range(remote)]
    bar = _progress_bar(progress, pb.n_paths, f"simulate ({pb.scheme}, {pb.backend}, "
                                               f"{runner!r})")
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            for unit, chunks in zip(units, executors.ordered_map(
                    runner, unit_stats, units, shared=(pb, record)), strict=True):
                for ci, (nb, mb, m2b, states) in zip(range(*unit), chunks, strict=True):
                    if record:
                        out[:, ci * size:ci * size + nb] = states
                    na = merge_chunk(na, mean, m2, nb, mb, m2b)
                    if bar is not None:
                        bar.update(nb)
            if on_driver:
                count = np.array([na], dtype=np.int64)
                states = _numba_chunk(pb, n_chunks - 1, record, count, mean, m2)
                if record:
                    out[:, (n_chunks - 1) * size:] = states
                if bar is not None:
                    bar.update(last_n)
    finally:
        if bar is not None:
            bar.close()
    return mean, m2, out
