"""The blocked rows of the env kernel (``kernel.BLOCK`` rows advanced lane by lane) against
the same rows advanced one at a time by the per-row code (a batch of one row never forms
a block), in every configuration: EM/SRA, noise on/off, OU disturbance, trajectory
recording, and angular rates large enough for the quaternion's sin/cos branch."""

from __future__ import annotations

import numpy as np
import pytest

from auv_gym.envs.config import StabilizeConfig
from auv_gym.envs.kernel import BLOCK, advance
from auv_gym.envs.rng import fill_rows, seed_streams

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
    advance(x, pose, d, tau, z, cfg.h, cfg.substeps, cfg.array("inv_scale"), cfg.array("c"),
            cfg.array("g_add"), cfg.array("g_rel"), cfg.scheme_id, cfg.has_noise,
            cfg.array("ou_a"), cfg.array("ou_b"), cfg.has_disturbance, dm, traj, record)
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
                np.testing.assert_allclose(b[i], o[0], rtol=1e-12, atol=1e-12)
