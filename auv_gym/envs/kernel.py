"""The fused substep loop shared by the single env and the native vector env (numba).

One call advances a batch of rows over one control step: ``n_sub`` SDE substeps of length
``h`` of eq. 3, ``dx = a(x, tau) dt + b dB``, each followed by the pose kinematics
(:mod:`auv_gym.envs.kinematics`) and one exact step of the OU disturbance
(:mod:`auv_gym.envs.disturbances`). It is the same arithmetic as the numpy references
:func:`auv_gym.integrators.em_step`, :func:`auv_gym.integrators.sra1_step` (drift of
:func:`auv_gym.dynamics.drift`), :func:`auv_gym.envs.kinematics.pose_substep` and
:meth:`auv_gym.envs.disturbances.OUDisturbance.step`, written as scalar loops so that a
(6,)-sized step costs microseconds instead of numpy's per-call overhead; the tests check it
against those references.

Random numbers: :func:`advance` (the single env) takes every standard normal of the
control step in ``z``, drawn by the caller in one ``self.np_random.standard_normal``
call; :func:`advance_streams` (the vector env) draws each row's normals from that row's
xoshiro256++ stream (:mod:`auv_gym.envs.rng`) just before advancing it. Both advance the
rows in blocks of :data:`BLOCK` rows, the loops over a block's rows innermost
(:func:`_advance_block`, which the compiler runs in SIMD lanes; a block's streams fill a
lane-last buffer, :func:`~auv_gym.envs.rng.fill_block`), and the rows after the last full
block with the per-row code :func:`_advance_row`; the two are the same arithmetic in the
same order and give the same bits.

Within a substep the quaternion exponential uses its Taylor series when the half-angle is
below 0.05 rad (truncation below 1e-15 relative, no sin/cos/sqrt) and ``math.sin/cos``
otherwise; the unit norm is restored to first order in the round-off (exact to ~1e-16).

Layout of ``z`` (shape (N, n_sub, k)), per substep:
    ``[0:6]``   ξ, the Brownian increment ΔW = √h ξ           (if the noise is not zero)
    ``[6:12]``  ζ, for SRA's I10 = ½ h^{3/2} (ξ + ζ/√3)      (if scheme is SRA and noise)
    ``[o:o+6]`` η, the OU innovation                         (if a disturbance is on;
                o = 0, 6 or 12 after the columns above)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from auv_gym._step import EM, SRA, sde_step
from auv_gym.dynamics import Array, VehicleParams
from auv_gym.envs.rng import fill_block, fill_row

# The kernels are compiled without fast-math: strict IEEE arithmetic in the written order
# makes a row's result the same bit for bit whether it is advanced alone, in a block's SIMD
# lanes or in a parallel thread (with contraction into FMAs or reassociation that choice
# would depend on how each context is vectorized), and lets a NaN propagate.

#: the scheme ids of the shared enum :class:`auv_gym._step.Scheme`
SCHEME_EM = EM
SCHEME_SRA = SRA


def vehicle_arrays(params: VehicleParams) -> tuple[Array, Array]:
    """(input_scale (6,), Euler coefficients c (3,)) in the form the kernel takes."""
    return (
        np.ascontiguousarray(params.input_scale, dtype=np.float64),
        np.ascontiguousarray(params.inertia_terms, dtype=np.float64),
    )


def normals_per_substep(has_noise: bool, scheme: int, has_disturbance: bool) -> int:
    """Columns k of ``z`` per substep for this configuration (see the module docstring)."""
    k = 0
    if has_noise:
        k += 12 if scheme == SCHEME_SRA else 6
    if has_disturbance:
        k += 6
    return k


@njit(cache=True)
def _advance_row(
    i, x, pose, dist, tau_cmd, z, h, n_sub, inv_scale, c, g_add, g_rel, scheme, has_noise,
    ou_a, ou_b, has_dist, dist_mean, traj, record,
):  # pragma: no cover - compiled
    """Advance row i over one control step, in place (the arguments: see :func:`advance`
    and :func:`pack_params`)."""
    sqrt_h = math.sqrt(h)
    sra = scheme == SCHEME_SRA
    col_eta = 0
    if has_noise:
        col_eta = 12 if sra else 6
    c0, c1, c2 = c[0], c[1], c[2]
    s0, s1, s2, s3, s4, s5 = (inv_scale[0], inv_scale[1], inv_scale[2], inv_scale[3],
                              inv_scale[4], inv_scale[5])
    half_h = 0.5 * h
    inv_n_sub = 1.0 / n_sub
    # below this half-angle the quaternion exponential's Taylor series is exact to round-off
    series_max2 = 0.05 * 0.05
    # diffusion diagonal g and accelerations from the commanded forces (per row)
    u0 = tau_cmd[i, 0] * s0
    u1 = tau_cmd[i, 1] * s1
    u2 = tau_cmd[i, 2] * s2
    u3 = tau_cmd[i, 3] * s3
    u4 = tau_cmd[i, 4] * s4
    u5 = tau_cmd[i, 5] * s5
    g0 = (g_add[0] + g_rel[0] * abs(u0)) * sqrt_h
    g1 = (g_add[1] + g_rel[1] * abs(u1)) * sqrt_h
    g2 = (g_add[2] + g_rel[2] * abs(u2)) * sqrt_h
    g3 = (g_add[3] + g_rel[3] * abs(u3)) * sqrt_h
    g4 = (g_add[4] + g_rel[4] * abs(u4)) * sqrt_h
    g5 = (g_add[5] + g_rel[5] * abs(u5)) * sqrt_h
    e0, e1, e2, e3, e4, e5 = u0, u1, u2, u3, u4, u5
    for j in range(6):
        dist_mean[i, j] = 0.0
    x1, x2, x3, x4, x5, x6 = x[i, 0], x[i, 1], x[i, 2], x[i, 3], x[i, 4], x[i, 5]
    if record:
        for j in range(6):
            traj[i, 0, j] = x[i, j]
    qw, qx, qy, qz = pose[i, 3], pose[i, 4], pose[i, 5], pose[i, 6]
    px, py, pz = pose[i, 0], pose[i, 1], pose[i, 2]
    # R(q) v at the start of the substep (kinematics.rotate)
    t0 = 2.0 * (qy * x3 - qz * x2)
    t1 = 2.0 * (qz * x1 - qx * x3)
    t2 = 2.0 * (qx * x2 - qy * x1)
    r0 = x1 + qw * t0 + (qy * t2 - qz * t1)
    r1 = x2 + qw * t1 + (qz * t0 - qx * t2)
    r2 = x3 + qw * t2 + (qx * t1 - qy * t0)
    for s in range(n_sub):
        if has_dist:
            # tau = tau_cmd + d, the disturbance held over the substep
            d0, d1, d2 = dist[i, 0], dist[i, 1], dist[i, 2]
            d3, d4, d5 = dist[i, 3], dist[i, 4], dist[i, 5]
            dist_mean[i, 0] += d0 * inv_n_sub
            dist_mean[i, 1] += d1 * inv_n_sub
            dist_mean[i, 2] += d2 * inv_n_sub
            dist_mean[i, 3] += d3 * inv_n_sub
            dist_mean[i, 4] += d4 * inv_n_sub
            dist_mean[i, 5] += d5 * inv_n_sub
            e0, e1, e2 = u0 + d0 * s0, u1 + d1 * s1, u2 + d2 * s2
            e3, e4, e5 = u3 + d3 * s3, u4 + d4 * s4, u5 + d5 * s5
        # --- SDE substep (eq. 3, the shared step auv_gym._step.sde_step) ---
        if has_noise:
            z1, z2, z3 = z[i, s, 0], z[i, s, 1], z[i, s, 2]
            z4, z5, z6 = z[i, s, 3], z[i, s, 4], z[i, s, 5]
        else:
            z1 = z2 = z3 = z4 = z5 = z6 = 0.0
        if sra and has_noise:
            v1, v2, v3 = z[i, s, 6], z[i, s, 7], z[i, s, 8]
            v4, v5, v6 = z[i, s, 9], z[i, s, 10], z[i, s, 11]
        else:
            v1 = v2 = v3 = v4 = v5 = v6 = 0.0
        n1, n2, n3, n4, n5, n6 = sde_step(
            scheme, (x1, x2, x3, x4, x5, x6), (e0, e1, e2, e3, e4, e5), (c0, c1, c2), h,
            (g0, g1, g2, g3, g4, g5), (z1, z2, z3, z4, z5, z6), (v1, v2, v3, v4, v5, v6))
        # --- pose kinematics (kinematics.pose_substep) ---
        wx, wy, wz = 0.5 * (x4 + n4), 0.5 * (x5 + n5), 0.5 * (x6 + n6)
        x1, x2, x3, x4, x5, x6 = n1, n2, n3, n4, n5, n6
        # exp(½ ω̄ h) = (cos φ, sin φ ω̄/|ω̄|), φ = |ω̄| h / 2
        phi2 = half_h * half_h * (wx * wx + wy * wy + wz * wz)
        if phi2 < series_max2:
            # Taylor series; truncation error < φ⁸/8! < 1e-15 φ² for φ < 0.05
            dw = 1.0 - phi2 * (0.5 - phi2 * (1.0 / 24.0 - phi2 * (1.0 / 720.0)))
            k = half_h * (1.0 - phi2 * (1.0 / 6.0 - phi2 * (1.0 / 120.0
                                                           - phi2 * (1.0 / 5040.0))))
        else:
            phi = math.sqrt(phi2)
            dw = math.cos(phi)
            k = half_h * math.sin(phi) / phi
        ex, ey, ez = k * wx, k * wy, k * wz
        nw = qw * dw - qx * ex - qy * ey - qz * ez
        nx = qw * ex + qx * dw + qy * ez - qz * ey
        ny = qw * ey - qx * ez + qy * dw + qz * ex
        nz = qw * ez + qx * ey - qy * ex + qz * dw
        # renormalise: |q|² = 1 + ε, ε at round-off level; 1/√(1+ε) = 1 - ε/2 + O(ε²)
        qn = 0.5 * (3.0 - (nw * nw + nx * nx + ny * ny + nz * nz))
        qw, qx, qy, qz = nw * qn, nx * qn, ny * qn, nz * qn
        t0 = 2.0 * (qy * x3 - qz * x2)
        t1 = 2.0 * (qz * x1 - qx * x3)
        t2 = 2.0 * (qx * x2 - qy * x1)
        m0 = x1 + qw * t0 + (qy * t2 - qz * t1)
        m1 = x2 + qw * t1 + (qz * t0 - qx * t2)
        m2 = x3 + qw * t2 + (qx * t1 - qy * t0)
        px += half_h * (r0 + m0)
        py += half_h * (r1 + m1)
        pz += half_h * (r2 + m2)
        r0, r1, r2 = m0, m1, m2
        # --- OU disturbance, exact step (disturbances.OUDisturbance.step) ---
        if has_dist:
            for j in range(6):
                dist[i, j] = ou_a[j] * dist[i, j] + ou_b[j] * z[i, s, col_eta + j]
        if record:
            traj[i, s + 1, 0], traj[i, s + 1, 1], traj[i, s + 1, 2] = x1, x2, x3
            traj[i, s + 1, 3], traj[i, s + 1, 4], traj[i, s + 1, 5] = x4, x5, x6
    x[i, 0], x[i, 1], x[i, 2], x[i, 3], x[i, 4], x[i, 5] = x1, x2, x3, x4, x5, x6
    pose[i, 0], pose[i, 1], pose[i, 2] = px, py, pz
    pose[i, 3], pose[i, 4], pose[i, 5], pose[i, 6] = qw, qx, qy, qz


#: Rows per block of the batched kernels (:func:`advance`, :func:`advance_streams`): the
#: rows of a block are advanced together, the inner loops running over the rows (lanes) of
#: structure-of-arrays buffers, so the compiler issues independent rows side by side (SIMD
#: lanes) instead of one latency-bound row at a time. Rows after the last full block take
#: the per-row code :func:`_advance_row`. The result of a row depends only on its inputs
#: (not on whether it falls in a full block: the arithmetic is the same, bit for bit).
BLOCK = 16

# rows of the (_NVAR, BLOCK) lane buffer of _advance_block
_X, _Q, _P, _R, _U, _G, _W, _DW, _K, _PHI2, _D, _DM = (0, 6, 10, 13, 16, 22, 28, 31, 32, 33,
                                                       34, 40)
_NVAR = 46


@njit(cache=True)
def _advance_block(
    i0, x, pose, dist, tau_cmd, zb, h, n_sub, inv_scale, c, g_add, g_rel, scheme, has_noise,
    ou_a, ou_b, has_dist, dist_mean, traj, record, buf,
):  # pragma: no cover - compiled
    """:func:`_advance_row` for the BLOCK rows i0, ..., i0 + BLOCK - 1 together, in place.

    The same arithmetic per row, with the loops over the rows innermost: ``zb`` (n_sub, k,
    BLOCK) holds the block's normals lane-last (``zb[s, j, l] = z[i0 + l, s, j]``);
    ``buf`` (_NVAR, BLOCK) is scratch. The quaternion exponential's rare large-angle
    branch (sin/cos) is applied after the vectorizable series, lane by lane.
    """
    sqrt_h = math.sqrt(h)
    sra = scheme == SCHEME_SRA
    col_eta = 0
    if has_noise:
        col_eta = 12 if sra else 6
    c0, c1, c2 = c[0], c[1], c[2]
    half_h = 0.5 * h
    inv_n_sub = 1.0 / n_sub
    series_max2 = 0.05 * 0.05
    for l in range(BLOCK):
        i = i0 + l
        for j in range(6):
            u = tau_cmd[i, j] * inv_scale[j]
            buf[_U + j, l] = u
            buf[_G + j, l] = (g_add[j] + g_rel[j] * abs(u)) * sqrt_h
            buf[_X + j, l] = x[i, j]
            buf[_D + j, l] = dist[i, j]
            buf[_DM + j, l] = 0.0
            if record:
                traj[i, 0, j] = x[i, j]
        for j in range(3):
            buf[_P + j, l] = pose[i, j]
        for j in range(4):
            buf[_Q + j, l] = pose[i, 3 + j]
        x1, x2, x3 = x[i, 0], x[i, 1], x[i, 2]
        qw, qx, qy, qz = pose[i, 3], pose[i, 4], pose[i, 5], pose[i, 6]
        t0 = 2.0 * (qy * x3 - qz * x2)
        t1 = 2.0 * (qz * x1 - qx * x3)
        t2 = 2.0 * (qx * x2 - qy * x1)
        buf[_R, l] = x1 + qw * t0 + (qy * t2 - qz * t1)
        buf[_R + 1, l] = x2 + qw * t1 + (qz * t0 - qx * t2)
        buf[_R + 2, l] = x3 + qw * t2 + (qx * t1 - qy * t0)
    for s in range(n_sub):
        for l in range(BLOCK):
            u0, u1, u2 = buf[_U, l], buf[_U + 1, l], buf[_U + 2, l]
            u3, u4, u5 = buf[_U + 3, l], buf[_U + 4, l], buf[_U + 5, l]
            if has_dist:
                d0, d1, d2 = buf[_D, l], buf[_D + 1, l], buf[_D + 2, l]
                d3, d4, d5 = buf[_D + 3, l], buf[_D + 4, l], buf[_D + 5, l]
                buf[_DM, l] += d0 * inv_n_sub
                buf[_DM + 1, l] += d1 * inv_n_sub
                buf[_DM + 2, l] += d2 * inv_n_sub
                buf[_DM + 3, l] += d3 * inv_n_sub
                buf[_DM + 4, l] += d4 * inv_n_sub
                buf[_DM + 5, l] += d5 * inv_n_sub
                e0 = u0 + d0 * inv_scale[0]
                e1 = u1 + d1 * inv_scale[1]
                e2 = u2 + d2 * inv_scale[2]
                e3 = u3 + d3 * inv_scale[3]
                e4 = u4 + d4 * inv_scale[4]
                e5 = u5 + d5 * inv_scale[5]
            else:
                e0, e1, e2, e3, e4, e5 = u0, u1, u2, u3, u4, u5
            x1, x2, x3 = buf[_X, l], buf[_X + 1, l], buf[_X + 2, l]
            x4, x5, x6 = buf[_X + 3, l], buf[_X + 4, l], buf[_X + 5, l]
            if has_noise:
                g0, g1, g2 = buf[_G, l], buf[_G + 1, l], buf[_G + 2, l]
                g3, g4, g5 = buf[_G + 3, l], buf[_G + 4, l], buf[_G + 5, l]
                z1, z2, z3 = zb[s, 0, l], zb[s, 1, l], zb[s, 2, l]
                z4, z5, z6 = zb[s, 3, l], zb[s, 4, l], zb[s, 5, l]
            else:
                g0 = g1 = g2 = g3 = g4 = g5 = 0.0
                z1 = z2 = z3 = z4 = z5 = z6 = 0.0
            if sra and has_noise:
                v1, v2, v3 = zb[s, 6, l], zb[s, 7, l], zb[s, 8, l]
                v4, v5, v6 = zb[s, 9, l], zb[s, 10, l], zb[s, 11, l]
            else:
                v1 = v2 = v3 = v4 = v5 = v6 = 0.0
            n1, n2, n3, n4, n5, n6 = sde_step(
                scheme, (x1, x2, x3, x4, x5, x6), (e0, e1, e2, e3, e4, e5), (c0, c1, c2),
                h, (g0, g1, g2, g3, g4, g5), (z1, z2, z3, z4, z5, z6),
                (v1, v2, v3, v4, v5, v6))
            wx, wy, wz = 0.5 * (x4 + n4), 0.5 * (x5 + n5), 0.5 * (x6 + n6)
            buf[_X, l], buf[_X + 1, l], buf[_X + 2, l] = n1, n2, n3
            buf[_X + 3, l], buf[_X + 4, l], buf[_X + 5, l] = n4, n5, n6
            buf[_W, l], buf[_W + 1, l], buf[_W + 2, l] = wx, wy, wz
            phi2 = half_h * half_h * (wx * wx + wy * wy + wz * wz)
            buf[_PHI2, l] = phi2
            buf[_DW, l] = 1.0 - phi2 * (0.5 - phi2 * (1.0 / 24.0 - phi2 * (1.0 / 720.0)))
            buf[_K, l] = half_h * (1.0 - phi2 * (1.0 / 6.0 - phi2 * (1.0 / 120.0
                                                                     - phi2 * (1.0 / 5040.0))))
            if has_dist:
                for j in range(6):
                    buf[_D + j, l] = (ou_a[j] * buf[_D + j, l]
                                      + ou_b[j] * zb[s, col_eta + j, l])
        for l in range(BLOCK):
            phi2 = buf[_PHI2, l]
            if not phi2 < series_max2:
                phi = math.sqrt(phi2)
                buf[_DW, l] = math.cos(phi)
                buf[_K, l] = half_h * math.sin(phi) / phi
        for l in range(BLOCK):
            dw, k = buf[_DW, l], buf[_K, l]
            ex, ey, ez = k * buf[_W, l], k * buf[_W + 1, l], k * buf[_W + 2, l]
            qw, qx, qy, qz = buf[_Q, l], buf[_Q + 1, l], buf[_Q + 2, l], buf[_Q + 3, l]
            nw = qw * dw - qx * ex - qy * ey - qz * ez
            nx = qw * ex + qx * dw + qy * ez - qz * ey
            ny = qw * ey - qx * ez + qy * dw + qz * ex
            nz = qw * ez + qx * ey - qy * ex + qz * dw
            qn = 0.5 * (3.0 - (nw * nw + nx * nx + ny * ny + nz * nz))
            qw, qx, qy, qz = nw * qn, nx * qn, ny * qn, nz * qn
            buf[_Q, l], buf[_Q + 1, l], buf[_Q + 2, l], buf[_Q + 3, l] = qw, qx, qy, qz
            x1, x2, x3 = buf[_X, l], buf[_X + 1, l], buf[_X + 2, l]
            t0 = 2.0 * (qy * x3 - qz * x2)
            t1 = 2.0 * (qz * x1 - qx * x3)
            t2 = 2.0 * (qx * x2 - qy * x1)
            m0 = x1 + qw * t0 + (qy * t2 - qz * t1)
            m1 = x2 + qw * t1 + (qz * t0 - qx * t2)
            m2 = x3 + qw * t2 + (qx * t1 - qy * t0)
            buf[_P, l] += half_h * (buf[_R, l] + m0)
            buf[_P + 1, l] += half_h * (buf[_R + 1, l] + m1)
            buf[_P + 2, l] += half_h * (buf[_R + 2, l] + m2)
            buf[_R, l], buf[_R + 1, l], buf[_R + 2, l] = m0, m1, m2
        if record:
            for l in range(BLOCK):
                for j in range(6):
                    traj[i0 + l, s + 1, j] = buf[_X + j, l]
    for l in range(BLOCK):
        i = i0 + l
        for j in range(6):
            x[i, j] = buf[_X + j, l]
            dist_mean[i, j] = buf[_DM + j, l]
            if has_dist:
                dist[i, j] = buf[_D + j, l]
        for j in range(3):
            pose[i, j] = buf[_P + j, l]
        for j in range(4):
            pose[i, 3 + j] = buf[_Q + j, l]


# --- the configuration, packed into one float64 array (see pack_params) ---------------------
_P_H, _P_NSUB, _P_SCHEME, _P_NOISE, _P_DIST, _P_RECORD = 0, 1, 2, 3, 4, 5
_P_INV, _P_C, _P_GADD, _P_GREL, _P_OUA, _P_OUB = 6, 12, 15, 21, 27, 33
N_PARAMS = 39


def pack_params(h, n_sub, inv_scale, c, g_add, g_rel, scheme, has_noise, ou_a, ou_b,
                has_dist, record):  # type: ignore[no-untyped-def]
    """The kernels' configuration in one float64 array (N_PARAMS,), built once per env.

    h: substep length (s); n_sub: number of substeps; inv_scale: (1/m, 1/m, 1/m, 1/Ix,
    1/Iy, 1/Iz); c: Euler coefficients (3,); g_add: additive noise intensities (6,); g_rel:
    force-proportional coefficients (6,) (row i's diffusion diagonal is ``g_add + g_rel
    |tau_cmd_i| inv_scale``: noise.py's two models, the force-proportional one scaling with
    the *commanded* forces); scheme: SCHEME_EM or SCHEME_SRA; has_noise: whether z holds
    noise columns; ou_a, ou_b: (6,) exact OU step coefficients for step h; has_dist: the
    disturbance is on; record: store the substep states into ``traj``. The integers and
    flags are stored as exact float64 values (n_sub < 2**53); the floats unchanged, so the
    kernels compute the same bits as with separate arguments.
    """
    p = np.empty(N_PARAMS)
    p[_P_H], p[_P_NSUB], p[_P_SCHEME] = float(h), float(int(n_sub)), float(int(scheme))
    p[_P_NOISE], p[_P_DIST], p[_P_RECORD] = float(bool(has_noise)), float(bool(has_dist)), \
        float(bool(record))
    for at, v, m in ((_P_INV, inv_scale, 6), (_P_C, c, 3), (_P_GADD, g_add, 6),
                     (_P_GREL, g_rel, 6), (_P_OUA, ou_a, 6), (_P_OUB, ou_b, 6)):
        p[at:at + m] = np.asarray(v, dtype=np.float64).reshape(m)
    return p


def config_params(cfg, record):  # type: ignore[no-untyped-def]
    """:func:`pack_params` of an :class:`auv_gym.envs.config.EnvConfig`."""
    return pack_params(cfg.h, cfg.substeps, cfg.array("inv_scale"), cfg.array("c"),
                       cfg.array("g_add"), cfg.array("g_rel"), cfg.scheme_id, cfg.has_noise,
                       cfg.array("ou_a"), cfg.array("ou_b"), cfg.has_disturbance, record)


@njit(cache=True, inline="always")
def _unpack(p):  # pragma: no cover - compiled
    """The arguments of :func:`_advance_row` / :func:`_advance_block` from pack_params."""
    return (p[_P_H], np.int64(p[_P_NSUB]), p[_P_INV:_P_INV + 6], p[_P_C:_P_C + 3],
            p[_P_GADD:_P_GADD + 6], p[_P_GREL:_P_GREL + 6], np.int64(p[_P_SCHEME]),
            p[_P_NOISE] != 0.0, p[_P_OUA:_P_OUA + 6], p[_P_OUB:_P_OUB + 6],
            p[_P_DIST] != 0.0, p[_P_RECORD] != 0.0)


@njit(cache=True, inline="always")
def _transpose_block(z, i0, zb):  # pragma: no cover - compiled
    """zb[s, j, l] = z[i0 + l, s, j] for the BLOCK rows from i0."""
    for l in range(BLOCK):
        for s in range(zb.shape[0]):
            for j in range(zb.shape[1]):
                zb[s, j, l] = z[i0 + l, s, j]

@njit(cache=True)
def advance(x, pose, dist, tau_cmd, z, params, dist_mean, traj):  # pragma: no cover
    """Advance every row over one control step, in place (serial; used by the single env).

    Args:
        x: states (N, 6), updated.
        pose: (N, 7) = NED position (3) and quaternion w, x, y, z (4), updated.
        dist: OU disturbance (N, 6) in N / N·m, updated (unused without a disturbance).
        tau_cmd: commanded forces and moments (N, 6), held over the control step.
        z: standard normals (N, n_sub, k), layout in the module docstring.
        params: the configuration packed by :func:`pack_params` (one float64 array, so a
            call passes 8 arguments: numba's dispatcher type-checks each one, ~0.2 us).
        dist_mean: (N, 6) output, the disturbance averaged over the substeps.
        traj: (N, n_sub + 1, 6) output of the states at the substep boundaries, if record.
    """
    (h, n_sub, inv_scale, c, g_add, g_rel, scheme, has_noise, ou_a, ou_b, has_dist,
     record) = _unpack(params)
    n = x.shape[0]
    nb = n // BLOCK
    zb = np.empty((n_sub, z.shape[2], BLOCK))
    buf = np.empty((_NVAR, BLOCK))
    for b in range(nb):
        i0 = b * BLOCK
        _transpose_block(z, i0, zb)
        _advance_block(i0, x, pose, dist, tau_cmd, zb, h, n_sub, inv_scale, c, g_add, g_rel,
                       scheme, has_noise, ou_a, ou_b, has_dist, dist_mean, traj, record, buf)
    for i in range(nb * BLOCK, n):
        _advance_row(i, x, pose, dist, tau_cmd, z, h, n_sub, inv_scale, c, g_add, g_rel,
                     scheme, has_noise, ou_a, ou_b, has_dist, dist_mean, traj, record)


@njit(cache=True)
def advance_streams(x, pose, dist, tau_cmd, z, params, dist_mean, traj,
                    streams):  # pragma: no cover - compiled
    """:func:`advance`, each row first drawing its normals from its own random stream.

    Used by the vector env: ``streams`` (N, 4) uint64 are the per-row xoshiro256++ states
    of :mod:`auv_gym.envs.rng` (updated). Row i's result depends only on row i's inputs
    and stream, and equals :func:`advance`'s with ``z[i]`` filled from that stream
    (:func:`~auv_gym.envs.rng.fill_row`). Here ``z`` is scratch: the rows after the last
    full block draw into ``z[i]``; a full block draws into a small lane-last buffer
    (:func:`~auv_gym.envs.rng.fill_block`) that stays in cache, and its normals are not
    kept (writing them back to ``z`` cost ~15% of a step at 1,024 rows).
    """
    (h, n_sub, inv_scale, c, g_add, g_rel, scheme, has_noise, ou_a, ou_b, has_dist,
     record) = _unpack(params)
    n = x.shape[0]
    nb = n // BLOCK
    zb = np.empty((n_sub, z.shape[2], BLOCK))
    buf = np.empty((_NVAR, BLOCK))
    st = np.empty((4, BLOCK), dtype=np.uint64)
    for b in range(nb):
        i0 = b * BLOCK
        fill_block(streams, i0, zb, st)
        _advance_block(i0, x, pose, dist, tau_cmd, zb, h, n_sub, inv_scale, c, g_add, g_rel,
                       scheme, has_noise, ou_a, ou_b, has_dist, dist_mean, traj, record, buf)
    for i in range(nb * BLOCK, n):
        fill_row(streams, i, z[i])
        _advance_row(i, x, pose, dist, tau_cmd, z, h, n_sub, inv_scale, c, g_add, g_rel,
                     scheme, has_noise, ou_a, ou_b, has_dist, dist_mean, traj, record)


@njit(cache=True, parallel=True)
def advance_streams_parallel(x, pose, dist, tau_cmd, z, params, dist_mean, traj,
                             streams):  # pragma: no cover - compiled
    """:func:`advance_streams` with rows in parallel threads (numba ``prange``).

    Bitwise equal to the serial version (rows are independent); worth it only on cores
    that are otherwise idle: under contention the thread pool's synchronization costs
    more than it saves.
    """
    (h, n_sub, inv_scale, c, g_add, g_rel, scheme, has_noise, ou_a, ou_b, has_dist,
     record) = _unpack(params)
    n = x.shape[0]
    nb = n // BLOCK
    for b in prange(nb):
        i0 = b * BLOCK
        zb = np.empty((n_sub, z.shape[2], BLOCK))
        buf = np.empty((_NVAR, BLOCK))
        st = np.empty((4, BLOCK), dtype=np.uint64)
        fill_block(streams, i0, zb, st)
        _advance_block(i0, x, pose, dist, tau_cmd, zb, h, n_sub, inv_scale, c, g_add, g_rel,
                       scheme, has_noise, ou_a, ou_b, has_dist, dist_mean, traj, record, buf)
    for i in range(nb * BLOCK, n):
        fill_row(streams, i, z[i])
        _advance_row(i, x, pose, dist, tau_cmd, z, h, n_sub, inv_scale, c, g_add, g_rel,
                     scheme, has_noise, ou_a, ou_b, has_dist, dist_mean, traj, record)
