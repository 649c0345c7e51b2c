"""The generators measured against the kernels' for issue 16 (private; benchmarks only).

Candidates for a faster normal generator than the kernels' scalar ziggurat on
xoshiro256++ (:mod:`auv_gym._rng`), and the generator before it. Used by nothing but
``scripts/bench_sde.py`` (its generator table, ``--only generators``),
``scripts/check_rng.py`` (``--generator bm`` / ``inv``) and ``tests/test_rng.py``; the
measured costs and why each loses on this project's machine are in the README
(Performance, "Issue 16": the generator-candidates table and the quiet re-run). The two-
pass lane ziggurat of that table is benchmark code (``scripts/bench_sde.py``).

- **Box–Muller across SIMD lanes** (:func:`fill_lanes_bm`; Box & Muller, Ann. Math.
  Statist. 29 (1958)): L xoshiro256++ streams advanced in one loop with no call, table or
  branch, so the compiler runs them in the vector unit's lanes; log, sin and cos are
  fdlibm's polynomials (e_log.c, k_sin.c, k_cos.c), branch-free, sqrt an instruction. One
  pair of normals from two 64-bit outputs r1, r2 of a stream::

      u  = (⌊r1 / 2¹¹⌋ + 1) 2⁻⁵³ ∈ (0, 1]           (53 bits; never 0)
      ρ  = √(-2 ln u)
      γ  = (π/4) t,  t = (r2 mod 2⁵⁰) 2⁻⁵⁰ ∈ [0, 1)  (50 bits)
      (c, s) = (cos γ, sin γ); the top three bits of r2 swap c and s and flip the sign
      of each (the eight reflections of the octant [0, π/4) tile the circle, so the
      angle is uniform on [0, 2π)); normals (ρ c, ρ s).

  |z| ≤ √(106 ln 2) = 8.57 (the normal law's mass beyond is 1e-17); a fill of odd length
  drops its last pair's second member. Not the kernels' generator because on this
  project's machine it was slower than the scalar ziggurat (measured; a lane-wise
  ziggurat was slower still: its table look-ups become AVX-512 gathers, about 3 ns per
  gathered entry here).
- **Inversion across SIMD lanes** (:func:`fill_lanes_inv`, :func:`normal_inv`): z = ±Φ⁻¹(p)
  by Wichura's AS241 (PPND16, Appl. Statist. 37 (1988); R's ``qnorm``; relative error
  below 2e-15 against scipy's ``ndtri``, tested), Horner with FMA. One 64-bit output per
  normal: the top bit is the sign and p = (⌊r / 2¹¹⌋ mod 2⁵² + ½) 2⁻⁵³ ∈ (0, ½), so
  |z| ≤ -Φ⁻¹(2⁻⁵⁴) = 8.29 and a stream's n-th normal is a function of its n-th output
  alone, whatever the block shape. Pass 1 runs the central rational (|p - ½| ≤ 0.425,
  85 % of draws: FMAs and one division) for every lane; the tail entries are compacted
  and evaluated contiguously (vectorized :func:`log_unit`, sqrt, one rational). Not the
  kernels' generator: on this project's machine it costs 1.6–1.8× the scalar ziggurat
  per normal (``scripts/bench_sde.py --only generators``), the central rational alone
  more than the ziggurat's whole draw.
- **xoshiro256** with the same ziggurat** (:func:`normal_ss`): the previous generator (one
  stream per chunk of paths), the benchmarks' baseline.

Lane fills give every stream exactly the numbers of its scalar draw loop, in order, bit for
bit (strict IEEE arithmetic, no fast-math), so a stream's numbers never depend on how many
lanes, rows or threads run beside it (tested).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit
from numba.core import types
from numba.extending import intrinsic

from auv_gym._rng import (
    _MASK52,
    _TWO_M53,
    _U1,
    _U11,
    ZIG_KI,
    advance,
    make_rare,
    next_pp,
    rotl,
    zig_layer,
)

_U5 = np.uint64(5)
_U7 = np.uint64(7)
_U9 = np.uint64(9)


# --- xoshiro256** with the kernels' ziggurat (the previous generator) -------------------
@njit(inline="always")
def next_ss(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """One xoshiro256** output and the new state (Blackman & Vigna's ``next``)."""
    result = rotl(s1 * _U5, _U7) * _U9
    s0, s1, s2, s3 = advance(s0, s1, s2, s3)
    return result, s0, s1, s2, s3


_rare_ss = make_rare(next_ss)


@njit(inline="always")
def normal_ss(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """:func:`auv_gym._rng.normal_pp` on xoshiro256** (the previous generator)."""
    r, s0, s1, s2, s3 = next_ss(s0, s1, s2, s3)
    idx, rabs, sign, x = zig_layer(r)
    if rabs < ZIG_KI[idx]:
        return x, s0, s1, s2, s3
    return _rare_ss(idx, rabs, sign, x, s0, s1, s2, s3)


@njit(cache=True)
def draw_raw_ss(state: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.uint64]:
    """``n`` raw outputs of xoshiro256**; ``state`` advances (for testing it against its C
    code)."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    out = np.empty(n, dtype=np.uint64)
    for i in range(n):
        out[i], s0, s1, s2, s3 = next_ss(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return out


# --- Box–Muller across SIMD lanes (the measured alternative) ---------------------------
@intrinsic
def _bits(typingctx, x):  # type: ignore[no-untyped-def]
    """The IEEE-754 bits of a float64 as an int64 (a bitcast)."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.bitcast(args[0], context.get_value_type(types.int64))

    return sig, codegen


@intrinsic
def _from_bits(typingctx, i):  # type: ignore[no-untyped-def]
    """The float64 whose IEEE-754 bits are the int64 i (a bitcast)."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.bitcast(args[0], context.get_value_type(types.float64))

    return sig, codegen


# fdlibm e_log.c
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
# fdlibm k_sin.c, k_cos.c (|x| <= π/4)
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
_SQRT2 = math.sqrt(2.0)
_MANT = np.int64(0x000FFFFFFFFFFFFF)
_ONE_BITS = np.int64(0x3FF0000000000000)
_I52 = np.int64(52)
_MASK50 = np.uint64((1 << 50) - 1)
_TWO_M50 = 2.0**-50
_PI_4 = math.pi / 4.0
_U61 = np.uint64(61)
_U62 = np.uint64(62)
_U63 = np.uint64(63)


@njit(inline="always")
def log_unit(u):  # type: ignore[no-untyped-def]
    """ln u for a normal positive float64 u (fdlibm's e_log.c, branch-free).

    u = 2^k x with x in [√2/2, √2); f = x - 1, s = f / (2 + f), and fdlibm's degree-14
    polynomial in s for ln(1 + f) (error below 1 ulp).
    """
    b = _bits(u)
    k = (b >> _I52) - np.int64(1023)
    x = _from_bits((b & _MANT) | _ONE_BITS)  # [1, 2)
    big = x > _SQRT2
    x = 0.5 * x if big else x
    k = k + 1 if big else k
    f = x - 1.0
    dk = np.float64(k)
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    r = t2 + t1
    hfsq = 0.5 * f * f
    return dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f)


@njit(inline="always")
def sincos_octant(x):  # type: ignore[no-untyped-def]
    """(sin x, cos x) for 0 <= x <= π/4 (fdlibm's k_sin.c / k_cos.c polynomials)."""
    z = x * x
    sn = x + x * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    r = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    cs = 1.0 - (0.5 * z - z * r)
    return sn, cs


@njit(inline="always")
def box_muller(r1, r2):  # type: ignore[no-untyped-def]
    """The pair of standard normals of two 64-bit outputs (see the module docstring)."""
    u = np.float64(np.int64((r1 >> _U11) + _U1)) * _TWO_M53  # < 2**53: exact via int64
    rho = math.sqrt(-2.0 * log_unit(u))
    sn, cs = sincos_octant(np.float64(np.int64(r2 & _MASK50)) * _TWO_M50 * _PI_4)
    swap = (r2 >> _U63) != 0
    a = cs if swap else sn
    c = sn if swap else cs
    a = -a if ((r2 >> _U62) & _U1) != 0 else a
    c = -c if ((r2 >> _U61) & _U1) != 0 else c
    return rho * c, rho * a


@njit(inline="always")
def fill_lanes_bm(st, out, row0, nrows):  # type: ignore[no-untyped-def]
    """``out[row0 + k, l]`` = stream l's next normal, for k < nrows and every lane l.

    ``st`` (4, L) uint64: the L streams' xoshiro256++ states, advanced; ``out`` (rows, L)
    float64. Rows go in Box–Muller pairs (k, k + 1); an odd nrows drops the last pair's
    second member. Lane l receives exactly the numbers of :func:`draw_normals_bm` on its
    state, in order. The lane loop has no call, table or branch: SIMD lanes.
    """
    L = st.shape[1]
    end = row0 + nrows
    for k in range(row0, end, 2):
        k2 = k + 1 if k + 1 < end else k  # an odd last row: the pair's second is dropped
        for l in range(L):
            s0, s1, s2, s3 = st[0, l], st[1, l], st[2, l], st[3, l]
            r1, s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
            r2, s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
            st[0, l], st[1, l], st[2, l], st[3, l] = s0, s1, s2, s3
            za, zb = box_muller(r1, r2)
            out[k2, l] = zb
            out[k, l] = za


@njit(cache=True)
def draw_normals_bm(state: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.float64]:
    """``n`` Box–Muller normals from one xoshiro256++ stream (scalar loop); ``state``
    advances."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    out = np.empty(n)
    for a in range(0, n, 2):
        r1, s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
        r2, s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
        za, zb = box_muller(r1, r2)
        out[a] = za
        if a + 1 < n:
            out[a + 1] = zb
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return out


@njit(cache=True, error_model="numpy")
def draw_lanes_bm(states: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.float64]:
    """(n, L) Box–Muller normals of the L streams ``states`` (4, L), drawn across SIMD
    lanes (:func:`fill_lanes_bm`)."""
    out = np.empty((n, states.shape[1]))
    fill_lanes_bm(states, out, 0, n)
    return out


@njit(cache=True)
def log_sincos(u: npt.NDArray[np.float64], x: npt.NDArray[np.float64]):  # type: ignore[no-untyped-def]
    """(ln u, sin x, cos x) elementwise with this module's polynomials (for testing)."""
    lg = np.empty_like(u)
    sn = np.empty_like(x)
    cs = np.empty_like(x)
    for i in range(u.size):
        lg[i] = log_unit(u[i])
    for i in range(x.size):
        sn[i], cs[i] = sincos_octant(x[i])
    return lg, sn, cs


# --- Inversion across SIMD lanes: z = Φ⁻¹(u), Wichura's AS241 (the measured candidate) ---
@intrinsic
def fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    """a·b + c rounded once (llvm.fma.f64: the FMA instruction, exact on every target)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.fma(*args)

    return sig, codegen


# Wichura (1988), Algorithm AS 241 (PPND16), Appl. Statist. 37, 477-484: coefficients of
# the three rational functions, constant term first (R's qnorm uses the same).
_AS_A = (3.3871328727963666080e0, 1.3314166789178437745e2, 1.9715909503065514427e3,
         1.3731693765509461125e4, 4.5921953931549871457e4, 6.7265770927008700853e4,
         3.3430575583588128105e4, 2.5090809287301226727e3)
_AS_B = (1.0, 4.2313330701600911252e1, 6.8718700749205790830e2, 5.3941960214247511077e3,
         2.1213794301586595867e4, 3.9307895800092710610e4, 2.8729085735721942674e4,
         5.2264952788528545610e3)
_AS_C = (1.42343711074968357734e0, 4.63033784615654529590e0, 5.76949722146069140550e0,
         3.64784832476320460504e0, 1.27045825245236838258e0, 2.41780725177450611770e-1,
         2.27238449892691845833e-2, 7.74545014278341407640e-4)
_AS_D = (1.0, 2.05319162663775882187e0, 1.67638483018380384940e0, 6.89767334985100004550e-1,
         1.48103976427480074590e-1, 1.51986665636164571966e-2, 5.47593808499534494600e-4,
         1.05075007164441684324e-9)
_AS_E = (6.65790464350110377720e0, 5.46378491116411436990e0, 1.78482653991729133580e0,
         2.96560571828504891230e-1, 2.65321895265761230930e-2, 1.24266094738807843860e-3,
         2.71155556874348757815e-5, 2.01033439929228813265e-7)
_AS_F = (1.0, 5.99832206555887937690e-1, 1.36929880922735805310e-1,
         1.48753612908506148525e-2, 7.86869131145613259100e-4, 1.84631831751005468180e-5,
         1.42151175831644588870e-7, 2.04426310338993978564e-15)
_TWO_M53H = 2.0**-53


@njit(inline="always")
def _horner7(k, t):  # type: ignore[no-untyped-def]
    """k[0] + k[1] t + … + k[7] t⁷ (Horner, one rounding per FMA)."""
    return fma(fma(fma(fma(fma(fma(fma(k[7], t, k[6]), t, k[5]), t, k[4]), t, k[3]), t,
                           k[2]), t, k[1]), t, k[0])


@njit(inline="always")
def inv_central(q):  # type: ignore[no-untyped-def]
    """Φ⁻¹(½ + q) for |q| ≤ 0.425: q A(r) / B(r), r = 0.180625 - q² (AS241's first
    region; no log, table or branch). Finite garbage outside the region."""
    r = 0.180625 - q * q
    return q * _horner7(_AS_A, r) / _horner7(_AS_B, r)


@njit(inline="always")
def inv_tail(p):  # type: ignore[no-untyped-def]
    """Φ⁻¹(p) for 0 < p < 0.075 (AS241's tail regions, branch-free): r = √(-ln p), C/D
    in r - 1.6 for r ≤ 5, E/F in r - 5 beyond (p < 1.4e-11), chosen by a select."""
    r = math.sqrt(-log_unit(p))
    far = r > 5.0
    t = r - 5.0 if far else r - 1.6
    num = fma(fma(fma(fma(fma(fma(fma(
        _AS_E[7] if far else _AS_C[7], t, _AS_E[6] if far else _AS_C[6]), t,
        _AS_E[5] if far else _AS_C[5]), t, _AS_E[4] if far else _AS_C[4]), t,
        _AS_E[3] if far else _AS_C[3]), t, _AS_E[2] if far else _AS_C[2]), t,
        _AS_E[1] if far else _AS_C[1]), t, _AS_E[0] if far else _AS_C[0])
    den = fma(fma(fma(fma(fma(fma(fma(
        _AS_F[7] if far else _AS_D[7], t, _AS_F[6] if far else _AS_D[6]), t,
        _AS_F[5] if far else _AS_D[5]), t, _AS_F[4] if far else _AS_D[4]), t,
        _AS_F[3] if far else _AS_D[3]), t, _AS_F[2] if far else _AS_D[2]), t,
        _AS_F[1] if far else _AS_D[1]), t, 1.0)
    return -(num / den)


@njit(inline="always")
def inv_half(r):  # type: ignore[no-untyped-def]
    """(p, negative) of a 64-bit output r: p = (⌊r / 2¹¹⌋ mod 2⁵² + ½) 2⁻⁵³ ∈ (0, ½), a
    uniform on the midpoints of a 2⁻⁵³ grid (exact, never 0 or ½), and the top bit."""
    p = (np.float64(np.int64((r >> _U11) & _MASK52)) + 0.5) * _TWO_M53H
    return p, (r >> _U63) != 0


@njit(inline="always")
def is_central(p):  # type: ignore[no-untyped-def]
    """AS241's central region |p - ½| ≤ 0.425, tested on q = p - ½ (exact)."""
    return p - 0.5 >= -0.425


@njit(inline="always")
def normal_inv(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """A standard normal by inversion (one xoshiro256++ output) and the new state:
    z = ±Φ⁻¹(p), the sign the output's top bit (the scalar form of :func:`fill_lanes_inv`,
    the same bits)."""
    r, s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
    p, neg = inv_half(r)
    z = inv_central(p - 0.5) if is_central(p) else inv_tail(p)
    return (-z if neg else z), s0, s1, s2, s3


@njit(inline="always")
def fill_lanes_inv(st, out, row0, nrows, pb, ti):  # type: ignore[no-untyped-def]
    """``out[row0 + k, l]`` = stream l's next normal by inversion, for k < nrows, every l.

    ``st`` (4, L) uint64 xoshiro256++ states (advanced); ``out`` (rows, L) C-contiguous;
    ``pb`` (nrows·L,) float64 and ``ti`` (nrows·L,) int64 scratch. Pass 1, across the SIMD
    lanes, no call, table or branch: the bits, p, and the central rational for every lane;
    pass 2 compacts the ~15 % tail entries (p < 0.075) into ``pb[:n]`` (branch-free);
    pass 3 evaluates the tail on them, contiguous (vectorized log of :func:`log_unit`,
    sqrt, one rational); pass 4 scatters them back. Each normal uses exactly one output
    of its stream, so a stream's numbers never depend on the block shape (the same bits as
    :func:`normal_inv` in a scalar loop; FMA is exactly rounded in every lane).
    """
    L = st.shape[1]
    a0, a1, a2, a3 = st[0], st[1], st[2], st[3]
    for k in range(nrows):
        o = out[row0 + k]
        base = k * L
        for l in range(L):
            s0, s1, s2, s3 = a0[l], a1[l], a2[l], a3[l]
            r, s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
            a0[l], a1[l], a2[l], a3[l] = s0, s1, s2, s3
            p, neg = inv_half(r)
            z = inv_central(p - 0.5)
            o[l] = -z if neg else z
            pb[base + l] = -p if neg else p
    flat = out[row0:row0 + nrows].reshape(nrows * L)
    n = 0
    for i in range(nrows * L):
        v = pb[i]
        pb[n] = v  # n <= i: a compaction in place
        ti[n] = i
        n += 0 if is_central(abs(v)) else 1
    for j in range(n):
        v = pb[j]
        z = inv_tail(abs(v))
        pb[j] = -z if v < 0.0 else z
    for j in range(n):
        flat[ti[j]] = pb[j]


@njit(cache=True, error_model="numpy")
def draw_lanes_inv(states: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.float64]:
    """(n, L) normals by inversion of the L streams ``states`` (4, L), drawn across SIMD
    lanes (:func:`fill_lanes_inv`, blocks of 64 rows)."""
    L = states.shape[1]
    out = np.empty((n, L))
    rows = 64
    pb = np.empty(rows * L)
    ti = np.empty(rows * L, dtype=np.int64)
    for k in range(0, n, rows):
        fill_lanes_inv(states, out, k, min(rows, n - k), pb, ti)
    return out


@njit(cache=True)
def draw_normals_inv(state: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.float64]:
    """``n`` normals by inversion from one xoshiro256++ stream (scalar :func:`normal_inv`);
    ``state`` advances."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    out = np.empty(n)
    for i in range(n):
        out[i], s0, s1, s2, s3 = normal_inv(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return out


@njit(cache=True)
def ppnd16(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Φ⁻¹(p) elementwise for 0 < p ≤ ½ with this module's AS241 (for testing)."""
    out = np.empty_like(p)
    for i in range(p.size):
        out[i] = inv_central(p[i] - 0.5) if is_central(p[i]) else inv_tail(p[i])
    return out
