"""Domain randomization (auv_gym.envs.randomize): the drawn parameters' ranges and laws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_gym.dynamics import PAPER_VEHICLE
from auv_gym.envs.config import DEFAULT_NOISE_REL, DEFAULT_TAU_MAX
from auv_gym.envs.randomize import DomainRandomizedEnv, Ranges
from auv_gym.noise import noise_preset

N_DRAWS = 4000


@pytest.fixture(scope="module")
def draws() -> list[dict]:
    rng = np.random.default_rng(123)
    return [Ranges().sample(rng, 0.5) for _ in range(N_DRAWS)]


def test_vehicle_within_twenty_percent_and_uniform(draws: list[dict]) -> None:
    m = np.array([d["vehicle"].mass for d in draws]) / PAPER_VEHICLE.mass
    ix = np.array([d["vehicle"].Ix for d in draws]) / PAPER_VEHICLE.Ix
    assert m.min() >= 0.8 and m.max() <= 1.2 and ix.min() >= 0.8 and ix.max() <= 1.2
    # U(0.8, 1.2): mean 1, sd 0.4/sqrt(12); the sample mean within 4 standard errors,
    # and both ends of the range reached (P(no draw in the outer 1 %) = 0.99^4000 ~ 4e-18)
    se = 0.4 / math.sqrt(12) / math.sqrt(N_DRAWS)
    assert abs(m.mean() - 1.0) < 4 * se and abs(ix.mean() - 1.0) < 4 * se
    assert m.min() < 0.804 and m.max() > 1.196
    # mass and inertia factors are independent draws
    assert abs(np.corrcoef(m, ix)[0, 1]) < 4 / math.sqrt(N_DRAWS)


def test_noise_presets_and_log_uniform_scale(draws: list[dict]) -> None:
    presets = [d["_preset"] for d in draws]
    for name in Ranges().noise_presets:  # uniform over 4 choices: 1000 ± 4·27 each
        assert abs(presets.count(name) - N_DRAWS / 4) < 4 * math.sqrt(N_DRAWS * 3 / 16)
    s = np.array([d["_scale"] for d in draws])
    assert s.min() >= 0.7 and s.max() <= 1.4
    # log-uniform: log s ~ U(log 0.7, log 1.4), mean at the midpoint
    lo, hi = math.log(0.7), math.log(1.4)
    se = (hi - lo) / math.sqrt(12) / math.sqrt(N_DRAWS)
    assert abs(np.log(s).mean() - (lo + hi) / 2) < 4 * se
    for d in draws:  # the intensities are the preset's times the drawn factor
        if d["_preset"] == "force-proportional":
            assert d["noise"] == "force-proportional"
            np.testing.assert_allclose(d["noise_rel"], np.multiply(DEFAULT_NOISE_REL,
                                                                   d["_scale"]))
        else:
            assert d["noise"] == "additive"
            np.testing.assert_allclose(
                d["gamma"], np.multiply(noise_preset(d["_preset"]).gamma, d["_scale"]))


def test_current_probability_and_ranges(draws: list[dict]) -> None:
    cur = [d["disturbance"] for d in draws if d["disturbance"] is not None]
    p = len(cur) / N_DRAWS  # Binomial(4000, 0.5)
    assert abs(p - 0.5) < 4 * math.sqrt(0.25 / N_DRAWS)
    frac = np.array([np.divide(c["std"], DEFAULT_TAU_MAX) for c in cur])
    assert np.all(frac >= 0) and np.all(frac <= 0.15)
    assert np.allclose(frac, frac[:, :1])  # the same fraction of tau_max on every axis
    t = np.array([c["correlation_time"] for c in cur])
    assert t.min() >= 0.5 and t.max() <= 5.0


def test_initial_box_scaled(draws: list[dict]) -> None:
    h = np.array([d["init_state_high"] for d in draws])
    assert np.allclose(h, h[:, :1]) and h.min() >= 0.25 and h.max() <= 0.75


def test_env_applies_the_draw_and_a_seed_fixes_the_episodes() -> None:
    env = DomainRandomizedEnv("AUVStabilize-v0")
    obs, info = env.reset(seed=7)
    cfg = env.env.config
    d = env.draw
    assert cfg.vehicle == d["vehicle"]
    np.testing.assert_array_equal(cfg.task.init_high, d["init_state_high"])
    assert info["randomization"]["vehicle"]["mass"] == d["vehicle"].mass
    assert (cfg.disturbance is None) == (d["disturbance"] is None)
    # the initial state lies in the drawn box
    assert np.all(np.abs(obs) <= np.asarray(d["init_state_high"]) + 1e-6)
    first = [obs]
    for _ in range(3):
        first.append(env.step(env.action_space.sample() * 0)[0])
    obs2, _ = env.reset()
    assert env.draw["vehicle"] != d["vehicle"]  # a new vehicle for the next episode
    again = DomainRandomizedEnv("AUVStabilize-v0")
    o, _ = again.reset(seed=7)
    rep = [o] + [again.step(np.zeros(6, dtype=np.float32))[0] for _ in range(3)]
    np.testing.assert_array_equal(np.array(first), np.array(rep))
    assert again.reset()[0].tolist() == obs2.tolist()


def test_episode_is_truncated_at_the_task_horizon() -> None:
    env = DomainRandomizedEnv("AUVStationKeep-v0", ranges=Ranges(noise_presets=("paper-low",)))
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, dtype=np.float32)
    for k in range(300):
        _, _, term, trunc, _ = env.step(a)
        if term:
            break
        assert trunc == (k == 299)


@pytest.mark.parametrize("kwargs, msg", [
    ({"mass_scale": (1.2, 0.8)}, "mass_scale"),
    ({"noise_scale": (0.0, 1.0)}, "noise_scale"),
    ({"current_probability": 1.5}, "current_probability"),
    ({"current_std": (0.0, 2.0)}, "current_std"),
    ({"noise_presets": ("stormy",)}, "noise_presets"),
    ({"noise_presets": ()}, "noise_presets"),
])
def test_bad_ranges_are_named(kwargs: dict, msg: str) -> None:
    with pytest.raises(ValueError, match=msg):
        Ranges(**kwargs)


def test_drawn_keys_cannot_be_fixed() -> None:
    with pytest.raises(ValueError, match="vehicle is drawn"):
        DomainRandomizedEnv("AUVStabilize-v0", vehicle="paper")
