"""scripts/rl_rest_gain.py: the finite-difference gain at rest against known linear laws."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="module")
def rest_gain():
    path = Path(__file__).resolve().parents[1] / "scripts" / "rl_rest_gain.py"
    spec = importlib.util.spec_from_file_location("rl_rest_gain", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class _Linear:
    def __init__(self, W, offset=0.0):
        self.W, self.offset = W, offset

    def select_action(self, obs, info=None):
        return (self.W @ np.asarray(obs, dtype=np.float64) + self.offset).astype(np.float32)


def test_jacobian_of_a_linear_law_is_its_matrix(rest_gain):
    W = np.random.default_rng(3).normal(size=(6, 6))
    J = rest_gain.rest_jacobian(_Linear(W, offset=0.3), 6, 0.01)
    np.testing.assert_allclose(J, W, atol=1e-4)  # float32 actions; the offset cancels


def test_ratios_of_a_scaled_gain(rest_gain):
    W = np.random.default_rng(4).normal(size=(6, 6)) + 5 * np.eye(6)
    ratios, proj = rest_gain.gain_ratios(0.5 * W, W)
    np.testing.assert_allclose(ratios, 0.5)
    assert proj == pytest.approx(0.5)
    _, proj_other = rest_gain.gain_ratios(np.eye(6), W)
    assert proj_other != pytest.approx(1.0)


def test_lqr_jacobian_is_minus_k(rest_gain):
    import gymnasium as gym

    import auv_gym  # noqa: F401
    from auv_gym.control import LQRController, lqr_design

    env = gym.make("AUVStabilize-v0")
    K, _ = lqr_design(env.unwrapped.config)
    J = rest_gain.rest_jacobian(LQRController.from_env(env.unwrapped), 6, 0.01)
    np.testing.assert_allclose(J, -K, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("argv", [["--step", "0", "x.zip"], ["--step", "nan", "x.zip"]])
def test_bad_step_exits_2(rest_gain, argv):
    with pytest.raises(SystemExit) as e:
        rest_gain.main(argv)
    assert e.value.code == 2


def test_missing_model_exits_2(rest_gain, tmp_path, capsys):
    assert rest_gain.main([str(tmp_path / "none.zip")]) == 2
    assert "no such model file" in capsys.readouterr().err
