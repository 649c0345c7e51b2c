"""The blocked rows of the env kernel (``kernel.BLOCK`` rows advanced lane by lane)
against the same rows advanced one at a time by the per-row code (a batch of one row never
forms a block): bit for bit (strict IEEE, same operation order), in every configuration:
EM/SRA, noise on/off, OU disturbance, trajectory recording, and angular rates large enough
for the quaternion's sin/cos branch; and the lane-wise fill of the random streams against
the generator's own draw loop."""

from __future__ import annotations

import numpy as np
import pytest

from auv_gym._rng import draw_normals
from auv_gym.envs.config import StabilizeConfig
from auv_gym.envs.kernel import BLOCK, advance, advance_streams, config_params
from auv_gym.envs.rng import ZIGGURAT_R, fill_block, fill_rows, seed_streams

CONFIGS = [
    {},
    {"scheme": "em"},
    {"noise": "none"},
    {"scheme": "em", "disturbance": {"std": 1.0}},
    {"disturbance": {"std": 1.0}},
]


def _run(cfg, x0, pose0, tau, d0, z, record):
    n = x0.shape[0]
    x, pose, d = x0.copy(), pose0.copy(), d0.copy()
    dm = np.zeros((n, 6))
    traj = np.zeros((n, cfg.substeps + 1, 6)) if record else np.zeros((1, 1, 6))
    advance(x, pose, d, tau, z, config_params(cfg, record), dm, traj)
    return x, pose, d, dm, traj


@pytest.mark.parametrize("record", [False, True])
@pytest.mark.parametrize("kw", CONFIGS)
def test_block_rows_equal_single_rows(kw, record):
    cfg = StabilizeConfig.from_kwargs(**kw)
    n = 2 * BLOCK + 3  # two full blocks and a tail
    rng = np.random.default_rng(7)
    x0 = rng.uniform(-0.5, 0.5, (n, 6))
    x0[: BLOCK // 2, 3:] = rng.uniform(-40.0, 40.0, (BLOCK // 2, 3))  # φ > 0.05: sin/cos
    q = rng.standard_normal((n, 4))
    pose0 = np.concatenate([rng.standard_normal((n, 3)),
                            q / np.linalg.norm(q, axis=1, keepdims=True)], axis=1)
    tau = rng.uniform(-20, 20, (n, 6))
    d0 = rng.standard_normal((n, 6))
    z = np.empty((n, cfg.substeps, cfg.normals_per_substep))
    fill_rows(seed_streams(rng, n), z)
    batch = _run(cfg, x0, pose0, tau, d0, z, record)
    assert np.all(np.isfinite(batch[0])) and np.all(np.isfinite(batch[1]))
    for i in range(n):
        one = _run(cfg, x0[i:i + 1], pose0[i:i + 1], tau[i:i + 1], d0[i:i + 1], z[i:i + 1],
                   record)
        for b, o in zip(batch, one):
            if record or b.shape[0] == n:
                np.testing.assert_array_equal(b[i], o[0])


def test_fill_block_is_the_generators_stream_lane_last():
    """The lane-wise fill gives each stream the variates of the generator's own draw loop
    (``_rng.draw_normals``), in order, its rare ziggurat branch (wedges and the tail
    beyond ZIGGURAT_R) included."""
    rng = np.random.default_rng(11)
    s = seed_streams(rng, BLOCK + 2)
    zb = np.empty((500, 20, BLOCK))
    s_blk = s.copy()
    fill_block(s_blk, 2, zb, np.empty((4, BLOCK), np.uint64))
    for l in range(BLOCK):
        st = s[2 + l].copy()
        np.testing.assert_array_equal(zb[:, :, l].ravel(), draw_normals(st, 500 * 20))
        np.testing.assert_array_equal(s_blk[2 + l], st)
    np.testing.assert_array_equal(s_blk[:2], s[:2])  # other streams untouched
    assert np.sum(np.abs(zb) > ZIGGURAT_R) > 0


def test_stream_kernel_equals_z_kernel_fed_the_generators_draws():
    """advance_streams (blocks filled lane-wise, then a tail) gives the bits of advance
    with z[i] = row i's stream as the generator's own draw loop produces it."""
    cfg = StabilizeConfig.from_kwargs(disturbance={"std": 1.0})
    n = BLOCK + 5
    rng = np.random.default_rng(3)
    s = seed_streams(rng, n)
    shape = (cfg.substeps, cfg.normals_per_substep)
    z = np.stack([draw_normals(s[i].copy(), shape[0] * shape[1]).reshape(shape)
                  for i in range(n)])
    x0, tau = rng.uniform(-1, 1, (n, 6)), rng.uniform(-20, 20, (n, 6))
    pose0 = np.tile([0, 0, 0, 1.0, 0, 0, 0], (n, 1))
    d0 = rng.standard_normal((n, 6))
    ref = _run(cfg, x0, pose0, tau, d0, z, True)
    x, pose, d = x0.copy(), pose0.copy(), d0.copy()
    dm, traj = np.zeros((n, 6)), np.zeros((n, cfg.substeps + 1, 6))
    advance_streams(x, pose, d, tau, np.empty_like(z), config_params(cfg, True), dm, traj, s)
    for a, b in zip((x, pose, d, dm, traj), ref):
        np.testing.assert_array_equal(a, b)
