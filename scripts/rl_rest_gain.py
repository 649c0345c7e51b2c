"""The feedback gain of saved agents at rest, against LQR's (AUVStabilize-v0, wrench).

For each model, the Jacobian J = ∂a/∂s of its deterministic action at the rest state
s = 0 by central differences, (a(s + h e_i) − a(s − h e_i)) / 2h, and beside LQR's
J_LQR = −K (the discrete LQR of the nominal env, ``auv_gym.control.lqr_design``). Prints
the per-axis ratio J_ii / J_LQR,ii and the projection ratio ⟨J, J_LQR⟩ / ⟨J_LQR, J_LQR⟩
(Frobenius inner product; 1 = LQR's gain, below 1 a softer feedback). A diagnostic of
``auv_gym/rl/TUNING.md``: a soft gain at rest costs little under white noise but much under
a persistent force (the offset it leaves is force / gain).

Usage:
    .venv/bin/python scripts/rl_rest_gain.py MODEL.zip [MODEL.zip ...] [--step 0.01]
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np


def rest_jacobian(policy: Any, n: int, step: float) -> np.ndarray:
    """(m, n) central-difference Jacobian of ``policy.select_action`` at s = 0."""
    cols = []
    for i in range(n):
        d = np.zeros(n, dtype=np.float32)
        d[i] = step
        plus = np.asarray(policy.select_action(d), dtype=np.float64)
        minus = np.asarray(policy.select_action(-d), dtype=np.float64)
        cols.append((plus - minus) / (2.0 * step))
    return np.stack(cols, axis=1)


def gain_ratios(J: np.ndarray, J_ref: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-axis diagonal ratios and the Frobenius projection ratio of J on J_ref."""
    return np.diag(J) / np.diag(J_ref), float(np.sum(J * J_ref) / np.sum(J_ref * J_ref))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("models", nargs="+", help="saved SAC/PPO .zip files")
    p.add_argument("--step", type=float, default=0.01,
                   help="finite-difference step in state units (default 0.01; LQR "
                        "saturates beyond about 0.06)")
    a = p.parse_args(argv)
    if not (np.isfinite(a.step) and a.step > 0):
        p.error(f"--step must be a positive number, got {a.step}")
    import gymnasium as gym

    import auv_gym  # noqa: F401  (registers the env)
    from auv_gym.control import LQRController
    from auv_gym.rl.policy import load_sb3_policy

    env = gym.make("AUVStabilize-v0")
    lqr = LQRController.from_env(env.unwrapped)
    n = lqr.K.shape[1]
    J_ref = rest_jacobian(lqr, n, a.step)
    print(f"lqr: diag(-K) {np.array2string(np.diag(J_ref), precision=2)}")
    for path in a.models:
        try:
            pol = load_sb3_policy(path)
        except ValueError as e:
            print(f"rl_rest_gain.py: {e}", file=sys.stderr)
            return 2
        ratios, proj = gain_ratios(rest_jacobian(pol, n, a.step), J_ref)
        print(f"{path}: gain ratio {proj:.2f}; per axis "
              f"{np.array2string(ratios, precision=2)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
