"""The env's numba substep kernel against the numpy references, the pose kinematics, and the
exactly discretized OU disturbance (analytic moments, √dt-consistency)."""

from __future__ import annotations

import numpy as np
import pytest

from auv_gym.dynamics import VehicleParams, drift
from auv_gym.envs import kinematics as kin
from auv_gym.envs.disturbances import OUDisturbance, as_disturbance
from auv_gym.envs.kernel import (
    SCHEME_EM,
    SCHEME_SRA,
    advance,
    normals_per_substep,
    pack_params,
    vehicle_arrays,
)
from auv_gym.integrators import em_step, sra1_step
from auv_gym.noise import PAPER_HIGH, ForceProportionalNoise

N = 64
PARAMS = VehicleParams(mass=123.8, Ix=5.46, Iy=5.29, Iz=5.72)


def _run_kernel(x, tau, z, h, n_sub, scheme, g_add, g_rel, dist=None, ou=None,
                params=PARAMS, record=False):
    x = x.copy()
    n = x.shape[0]
    pose = np.zeros((n, 7))
    pose[:, 3] = 1.0
    d = np.zeros((n, 6)) if dist is None else dist.copy()
    a, b = (np.ones(6), np.zeros(6)) if ou is None else ou.coefficients(h)
    inv_scale, c = vehicle_arrays(params)
    dm = np.zeros((n, 6))
    traj = np.zeros((n, n_sub + 1, 6)) if record else np.zeros((1, 1, 6))
    has_noise = bool(np.any(g_add > 0) or np.any(g_rel > 0))
    params = pack_params(h, n_sub, inv_scale, c, g_add, g_rel, scheme, has_noise, a, b,
                         dist is not None, record)
    advance(x, pose, d, tau, z, params, dm, traj)
    return x, pose, d, dm, traj


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def test_drift_noise_free_em_substep_is_x_plus_h_drift(rng):
    """One noise-free EM substep of the kernel is x + h a(x, tau) with dynamics.drift."""
    x = rng.uniform(-2, 2, (N, 6))
    tau = rng.uniform(-20, 20, (N, 6))
    h = 0.01
    z = np.zeros((N, 1, 0))
    out, *_ = _run_kernel(x, tau, z, h, 1, SCHEME_EM, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose((out - x) / h, drift(x, tau, PARAMS), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("scheme", [SCHEME_EM, SCHEME_SRA])
def test_substeps_equal_reference_steps_additive(rng, scheme):
    """n substeps of the kernel = n calls of integrators.em_step / sra1_step, same normals."""
    x0 = rng.uniform(-1, 1, (N, 6))
    tau = rng.uniform(-20, 20, (N, 6))
    h, n_sub = 0.01, 5
    g = np.asarray(PAPER_HIGH.gamma) * 30.0  # large, so the noise terms matter
    k = normals_per_substep(True, scheme, False)
    z = rng.standard_normal((N, n_sub, k))
    out, *_ = _run_kernel(x0, tau, z, h, n_sub, scheme, g, np.zeros(6))
    ref = x0.copy()
    for s in range(n_sub):
        xi = z[:, s, :6]
        dW = np.sqrt(h) * xi
        if scheme == SCHEME_EM:
            ref = em_step(ref, tau, g, h, dW, PARAMS)
        else:
            dI10 = 0.5 * h * np.sqrt(h) * (xi + z[:, s, 6:12] / np.sqrt(3.0))
            ref = sra1_step(ref, tau, g, h, dW, dI10, PARAMS)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-14)


def test_force_proportional_noise_uses_noise_diag(rng):
    """Force-proportional noise: the kernel's b is ForceProportionalNoise.diag(tau)."""
    rel = np.array([0.1, 0.2, 0.05, 0.3, 0.1, 0.2])
    model = ForceProportionalNoise(tuple(rel))
    x0 = rng.uniform(-1, 1, (N, 6))
    tau = rng.uniform(-20, 20, (N, 6))
    h = 0.01
    z = rng.standard_normal((N, 1, 12))
    out, *_ = _run_kernel(x0, tau, z, h, 1, SCHEME_SRA, np.zeros(6), rel)
    g = model.diag(tau, PARAMS)
    xi = z[:, 0, :6]
    dW = np.sqrt(h) * xi
    dI10 = 0.5 * h * np.sqrt(h) * (xi + z[:, 0, 6:] / np.sqrt(3.0))
    np.testing.assert_allclose(out, sra1_step(x0, tau, g, h, dW, dI10, PARAMS),
                               rtol=1e-12, atol=1e-14)


def test_disturbance_is_added_to_tau_and_steps_exactly(rng):
    """With the OU disturbance: x steps with tau + d_k, and d follows OUDisturbance.step."""
    ou = OUDisturbance(std=(2, 1, 3, 0.1, 0.2, 0.3), correlation_time=(0.5, 1, 2, 0.5, 1, 2))
    x0 = rng.uniform(-1, 1, (N, 6))
    tau = rng.uniform(-20, 20, (N, 6))
    d0 = ou.stationary(rng.standard_normal((N, 6)))
    h, n_sub = 0.01, 4
    g = np.asarray(PAPER_HIGH.gamma)
    z = rng.standard_normal((N, n_sub, normals_per_substep(True, SCHEME_EM, True)))
    out, _, d_out, d_mean, _ = _run_kernel(x0, tau, z, h, n_sub, SCHEME_EM, g, np.zeros(6),
                                           dist=d0, ou=ou)
    ref, d = x0.copy(), d0.copy()
    ds = []
    for s in range(n_sub):
        ref = em_step(ref, tau + d, g, h, np.sqrt(h) * z[:, s, :6], PARAMS)
        ds.append(d)
        d = ou.step(d, h, z[:, s, 6:12])
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d_out, d, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(d_mean, np.mean(ds, axis=0), rtol=1e-12, atol=1e-14)


def test_pose_matches_numpy_reference(rng):
    """The kernel's pose update is kinematics.pose_substep, substep by substep."""
    # large rates (half-angle φ > 0.05: sin/cos) in half the rows, small (Taylor series) in
    # the others
    x0 = rng.uniform(-3, 3, (N, 6)) * np.where(np.arange(N) < N // 2, 1.0, 0.1)[:, None]
    tau = rng.uniform(-20, 20, (N, 6))
    h, n_sub = 0.05, 6
    z = rng.standard_normal((N, n_sub, 6))
    g = np.asarray(PAPER_HIGH.gamma)
    out, pose, _, _, traj = _run_kernel(x0, tau, z, h, n_sub, SCHEME_EM, g, np.zeros(6),
                                        record=True)
    p = np.zeros((N, 3))
    q = np.tile(kin.IDENTITY_QUATERNION, (N, 1))
    for s in range(n_sub):
        p, q = kin.pose_substep(p, q, traj[:, s], traj[:, s + 1], h)
    np.testing.assert_allclose(traj[:, -1], out)
    np.testing.assert_allclose(pose[:, :3], p, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(pose[:, 3:], q, rtol=1e-12, atol=1e-13)


# ----- kinematics reference ----------------------------------------------------------------
def test_quaternion_helpers_are_consistent(rng):
    q = rng.standard_normal((20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.standard_normal((20, 3))
    R = kin.rotation_matrix(q)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, v), kin.rotate(q, v), atol=1e-14)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-13)
    # R(q ⊗ r) = R(q) R(r)
    r = np.roll(q, 3, axis=0)
    np.testing.assert_allclose(kin.rotation_matrix(kin.quat_multiply(q, r)),
                               R @ kin.rotation_matrix(r), atol=1e-13)
    # exp of a rotation about z by θ rotates e_x to (cos θ, sin θ, 0)
    th = 0.7
    qz = kin.quat_exp([0.0, 0.0, th])
    np.testing.assert_allclose(kin.rotate(qz, [1.0, 0, 0]), [np.cos(th), np.sin(th), 0],
                               atol=1e-15)
    np.testing.assert_allclose(kin.yaw_pitch_roll(qz), [th, 0, 0], atol=1e-15)
    np.testing.assert_array_equal(kin.quat_exp(np.zeros(3)), kin.IDENTITY_QUATERNION)


def test_pose_substep_exact_for_constant_rotation_and_translation():
    w = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.1])
    q = kin.IDENTITY_QUATERNION
    p = np.zeros(3)
    for _ in range(100):
        p, q = kin.pose_substep(p, q, w, w, 0.01)
    np.testing.assert_allclose(q, kin.quat_exp(w[3:] * 1.0), atol=1e-14)
    v = np.array([0.5, -0.1, 0.2, 0, 0, 0])
    p2, q2 = np.zeros(3), kin.IDENTITY_QUATERNION
    for _ in range(100):
        p2, q2 = kin.pose_substep(p2, q2, v, v, 0.01)
    np.testing.assert_allclose(p2, v[:3] * 1.0, atol=1e-14)
    np.testing.assert_array_equal(q2, kin.IDENTITY_QUATERNION)


# ----- OU disturbance ----------------------------------------------------------------------
def test_ou_validation():
    with pytest.raises(ValueError, match="std"):
        OUDisturbance(std=-1.0)
    with pytest.raises(ValueError, match="correlation_time"):
        OUDisturbance(std=1.0, correlation_time=0.0)
    with pytest.raises(ValueError, match="correlation_time"):
        OUDisturbance(std=1.0, correlation_time=np.nan)
    with pytest.raises(ValueError, match="disturbance"):
        as_disturbance({"sigma": 1.0})
    with pytest.raises(ValueError, match="disturbance"):
        as_disturbance(3.0)
    assert as_disturbance({"std": 0.0}) is None
    assert as_disturbance({"std": 1.0, "correlation_time": 2.0}) == OUDisturbance(1.0, 2.0)


@pytest.mark.parametrize("h", [0.1, 0.025])
def test_ou_stationary_variance_and_autocorrelation(h):
    """Var d = σ², Corr(d_t, d_{t+lag}) = e^{-lag/T} for two step sizes (√dt-consistency).

    The oracle is the continuous OU law; M paths, checked at lags 0.5, 1 and 2 s with 5
    standard errors: ρ̂ = mean(d_0 d_lag)/σ² has SE √(1 + ρ²)/√M (bivariate normal), a
    sample variance σ² √(2/M).
    """
    sigma = np.array([1.0, 2.0, 0.5, 0.1, 0.2, 0.3])
    T = np.array([0.5, 1.0, 2.0, 0.5, 1.0, 2.0])
    ou = OUDisturbance(tuple(sigma), tuple(T))
    M = 20000
    rng = np.random.default_rng(11)
    d = ou.stationary(rng.standard_normal((M, 6)))
    d0 = d.copy()
    lags = {}
    t = 0.0
    for k in range(1, round(2.0 / h) + 1):
        d = ou.step(d, h, rng.standard_normal((M, 6)))
        t = k * h
        for lag in (0.5, 1.0, 2.0):
            if abs(t - lag) < 1e-9:
                lags[lag] = d.copy()
    var = d.var(axis=0)
    assert np.all(np.abs(var - sigma**2) < 5 * sigma**2 * np.sqrt(2 / M))
    for lag, dl in lags.items():
        rho = np.mean(d0 * dl, axis=0) / sigma**2
        expect = ou.autocorrelation(lag)
        se = np.sqrt(1 + expect**2) / np.sqrt(M)
        assert np.all(np.abs(rho - expect) < 5 * se), (lag, rho, expect)


def test_ou_coefficients_compose_over_steps():
    """Two exact steps of h equal one exact step of 2h in law: a(2h) = a(h)², and
    b(2h)² = a(h)² b(h)² + b(h)² (variance of the composed innovation)."""
    ou = OUDisturbance((1.0, 2.0, 3.0, 0.1, 0.2, 0.3), (0.3, 1, 3, 0.3, 1, 3))
    a1, b1 = ou.coefficients(0.01)
    a2, b2 = ou.coefficients(0.02)
    np.testing.assert_allclose(a2, a1**2, rtol=1e-14)
    np.testing.assert_allclose(b2**2, a1**2 * b1**2 + b1**2, rtol=1e-12)
    with pytest.raises(ValueError, match="h"):
        ou.coefficients(0.0)
