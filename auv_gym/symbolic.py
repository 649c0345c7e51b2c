"""Symbolic (sympy) derivation of the moment equations 5–8 from the backward operator.

An independent derivation of what :mod:`auv_gym.moments` computes numerically, so that the
paper's eq. 7–8 and the errata of SPEC §3 can be seen derived rather than asserted:

1. The drift a(x, tau) of eq. 2 is built from symbols (m, Ix, Iy, Iz, X..N, x1..x6), and
   the diffusion from b = diag(g1..g6) (or, force-proportional, diag(gX X/m, …)); then
   b bᵀ = diag(b²) — no mixed terms (SPEC §3, erratum 2).
2. The Kolmogorov backward operator (eq. A.2)
   ``L'φ = Σ_i a_i ∂φ/∂x_i + ½ Σ_ij (b bᵀ)_ij ∂²φ/∂x_i∂x_j``
   is applied to φ = x_i and φ = x_i x_j; by Dynkin's formula d/dt E[φ] = E[L'φ].
3. E[·] of the resulting polynomials is written in raw moments E[x_p x_q …]; moments of
   order 1 and 2 are replaced by <x_p> and <x_p><x_q> + P_pq (a definition, exact), and
   the third-order moments by Isserlis' theorem (exact for a Gaussian: the *closure*).
4. dP_ij/dt = d E[x_i x_j]/dt - <x_i> d<x_j>/dt - <x_j> d<x_i>/dt, expanded.

No Jacobian or Hessian formula is used. The result is compared with the paper's eq. 7
and eq. 8 as printed (:func:`paper_eq7`, :func:`paper_eq8`, :func:`compare_with_paper`):
eq. 7's A6 has N/Ix where the derivation gives N/Iz (erratum 1); eq. 7's other entries and
all six diagonal entries of eq. 8 agree with the derivation exactly; eq. 8 omits the 15
off-diagonal entries (erratum 3). The mixed diffusion terms that the paper prints in
eq. 4 and eq. A.3 (erratum 2) are transcribed in :data:`PAPER_MIXED_TERMS` and shown to
be absent from the derivation.

:func:`fokker_planck` forms the Fokker–Planck operator as the formal adjoint of L'
(eq. A.1) and :func:`divergence` shows ∂a_i/∂x_i = 0 (SPEC §1), so that
L p = -a·∇p + ½ Σ g_i² ∂²p/∂x_i².

Everything is cached (:func:`derive_moment_equations` takes about a second once).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np
import sympy as sp

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams

# --------------------------------------------------------------------------- symbols

mass, Ix, Iy, Iz = sp.symbols("m Ix Iy Iz", positive=True)
#: Vehicle parameters (m, Ix, Iy, Iz).
PARAMS = (mass, Ix, Iy, Iz)
#: Forces and moments (X, Y, Z, K, M, N).
TAU = sp.symbols("X Y Z K M N", real=True)
#: State variables x1..x6 = (vx, vy, vz, p, q, r).
X_VARS = sp.symbols("x1:7", real=True)
#: Additive noise intensities g1..g6 (b = diag(g)).
GAMMA = sp.symbols("g1:7", nonnegative=True)
#: Force-proportional relative intensities (b = diag(gX X/m, …, gN N/Iz)).
GAMMA_REL = sp.symbols("gX gY gZ gK gM gN", nonnegative=True)
#: Means <x1>..<x6>.
MU = sp.symbols("<x1> <x2> <x3> <x4> <x5> <x6>", real=True)
_P_SYM = {(i, j): sp.Symbol(f"P{i + 1}{j + 1}", real=True)
          for i in range(STATE_DIM) for j in range(i, STATE_DIM)}
#: The 21 covariance unknowns P_ij, i ≤ j, in row-major upper-triangle order.
P_UPPER = tuple(_P_SYM[k] for k in sorted(_P_SYM))


def P(i: int, j: int) -> sp.Symbol:
    """The covariance symbol P_ij for 0-based indices (symmetric: P(i, j) is P(j, i))."""
    return _P_SYM[(min(i, j), max(i, j))]


def drift_symbolic() -> tuple[sp.Expr, ...]:
    """The drift a(x, tau) of eq. 2 (SPEC §1) with a6 = N/Iz + (Ix-Iy)/Iz x4 x5."""
    x1, x2, x3, x4, x5, x6 = X_VARS
    X, Y, Z, K, M, N = TAU
    return (
        X / mass + x2 * x6 - x3 * x5,
        Y / mass + x3 * x4 - x1 * x6,
        Z / mass + x1 * x5 - x2 * x4,
        K / Ix + (Iy - Iz) / Ix * x5 * x6,
        M / Iy + (Iz - Ix) / Iy * x4 * x6,
        N / Iz + (Ix - Iy) / Iz * x4 * x5,
    )


def diffusion_symbolic(force_proportional: bool = False) -> sp.Matrix:
    """b of eq. 3: diag(g1..g6), or force-proportional diag(gX X/m, …, gN N/Iz)."""
    if force_proportional:
        scale = (mass, mass, mass, Ix, Iy, Iz)
        return sp.diag(*[g * t / s for g, t, s in zip(GAMMA_REL, TAU, scale)])
    return sp.diag(*GAMMA)


def backward_operator(phi: sp.Expr, force_proportional: bool = False) -> sp.Expr:
    """L'φ = Σ a_i ∂φ/∂x_i + ½ Σ (b bᵀ)_ij ∂²φ/∂x_i∂x_j (eq. A.2), with b bᵀ from b."""
    a = drift_symbolic()
    b = diffusion_symbolic(force_proportional)
    D = b * b.T
    out = sum(a[i] * sp.diff(phi, X_VARS[i]) for i in range(STATE_DIM))
    for i in range(STATE_DIM):
        for j in range(STATE_DIM):
            if D[i, j] != 0:
                out += sp.Rational(1, 2) * D[i, j] * sp.diff(phi, X_VARS[i], X_VARS[j])
    return sp.expand(out)


# ------------------------------------------------------------------ moments, closure


@cache
def raw_moment(indices: tuple[int, ...]) -> sp.Symbol:
    """The symbol E[x_i x_j …] for sorted 0-based ``indices`` (a raw, unclosed moment)."""
    name = "*".join(f"x{i + 1}" for i in sorted(indices))
    return sp.Symbol(f"E[{name}]", real=True)


def expectation(poly: sp.Expr) -> sp.Expr:
    """E[poly] for a polynomial in x1..x6, written in raw moments E[x_p x_q …] (exact)."""
    expr = sp.Poly(sp.expand(poly), *X_VARS)
    out = sp.Integer(0)
    for monom, coeff in expr.terms():
        idx = tuple(itertools.chain.from_iterable([k] * e for k, e in enumerate(monom)))
        out += coeff * (raw_moment(idx) if idx else 1)
    return out


def isserlis(indices: Sequence[int]) -> sp.Expr:
    """E[Π x_k] of a Gaussian vector in means and covariances (Isserlis / Wick).

    Sum over all partial pairings: paired indices contribute P_pq, unpaired ones <x_p>.
    For one or two indices this is the definition of mean and covariance (exact for any
    law); for three or more it is the Gaussian closure.
    """
    idx = list(indices)
    if not idx:
        return sp.Integer(1)
    first, rest = idx[0], idx[1:]
    out = MU[first] * isserlis(rest)
    for k, other in enumerate(rest):
        out += P(first, other) * isserlis(rest[:k] + rest[k + 1:])
    return out


def gaussian_closure(expr: sp.Expr) -> sp.Expr:
    """Replace every raw moment E[x_p …] in ``expr`` by :func:`isserlis`."""
    subs = {}
    for s in expr.free_symbols:
        name = s.name
        if name.startswith("E[") and name.endswith("]"):
            idx = tuple(int(v[1:]) - 1 for v in name[2:-1].split("*"))
            subs[s] = isserlis(idx)
    return sp.expand(expr.xreplace(subs))


@dataclass(frozen=True)
class MomentEquations:
    """The derived moment equations.

    Attributes:
        dmean: d<x_i>/dt, 6×1 (eq. 5a / eq. 7), in <x>, P, tau and the parameters.
        dcov: dP_ij/dt, 6×6 symmetric (eq. 5b / eq. 8 and its off-diagonal entries).
        dsecond_raw: d E[x_i x_j]/dt before the closure, 6×6, in raw moments up to
            order 3: the hierarchy that the Gaussian closure truncates.
        force_proportional: which diffusion model was used.
    """

    dmean: sp.Matrix
    dcov: sp.Matrix
    dsecond_raw: sp.Matrix
    force_proportional: bool

    def noise_symbols(self) -> tuple[sp.Symbol, ...]:
        return GAMMA_REL if self.force_proportional else GAMMA


@lru_cache(maxsize=2)
def derive_moment_equations(force_proportional: bool = False) -> MomentEquations:
    """Derive eq. 5a/5b for the vehicle SDE from the backward operator (eq. A.2).

    d<x_i>/dt = E[L' x_i] (exact: L' x_i = a_i is quadratic, so only first and second
    moments enter); d E[x_i x_j]/dt = E[L'(x_i x_j)], closed with Isserlis' theorem for the
    third moments; then dP_ij/dt = dE[x_i x_j]/dt - <x_i> d<x_j>/dt - <x_j> d<x_i>/dt.
    """
    dmean = [gaussian_closure(expectation(backward_operator(X_VARS[i], force_proportional)))
             for i in range(STATE_DIM)]
    raw = sp.zeros(STATE_DIM, STATE_DIM)
    dcov = sp.zeros(STATE_DIM, STATE_DIM)
    for i in range(STATE_DIM):
        for j in range(i, STATE_DIM):
            r = expectation(backward_operator(X_VARS[i] * X_VARS[j], force_proportional))
            raw[i, j] = raw[j, i] = r
            d = gaussian_closure(r) - MU[i] * dmean[j] - MU[j] * dmean[i]
            dcov[i, j] = dcov[j, i] = sp.expand(d)
    return MomentEquations(sp.Matrix(dmean), dcov, raw, force_proportional)


def lambdify_moment_equations(
    force_proportional: bool = False,
) -> Callable[[Array, Array, Array, VehicleParams, Sequence[float]], tuple[Array, Array]]:
    """A numeric function f(mean, P, tau, params, gamma) → (dmean (6,), dP (6, 6)).

    Built by sympy.lambdify from :func:`derive_moment_equations`; ``gamma`` is (g1..g6),
    or the relative coefficients with ``force_proportional``.
    """
    eqs = derive_moment_equations(force_proportional)
    args = (*PARAMS, *TAU, *eqs.noise_symbols(), *MU, *P_UPPER)
    fm = sp.lambdify(args, list(eqs.dmean), modules="numpy", dummify=True)
    upper = [eqs.dcov[i, j] for i in range(STATE_DIM) for j in range(i, STATE_DIM)]
    fp = sp.lambdify(args, upper, modules="numpy", dummify=True)
    iu = np.triu_indices(STATE_DIM)

    def f(mean: Array, Pm: Array, tau: Array, params: VehicleParams,
          gamma: Sequence[float]) -> tuple[Array, Array]:
        vals = (params.mass, params.Ix, params.Iy, params.Iz, *np.asarray(tau, float),
                *np.asarray(gamma, float), *np.asarray(mean, float),
                *np.asarray(Pm, float)[iu])
        dm = np.array(fm(*vals), dtype=np.float64)
        dP = np.zeros((STATE_DIM, STATE_DIM))
        dP[iu] = np.array(fp(*vals), dtype=np.float64)
        dP[iu[1], iu[0]] = dP[iu]
        return dm, dP

    return f


# ------------------------------------------------------------- the paper as printed


def paper_eq7() -> tuple[sp.Expr, ...]:
    """Eq. 7 of the paper AS PRINTED (A1..A6), including its A6 = N/Ix + … (erratum 1)."""
    m1, m2, m3, m4, m5, m6 = MU
    X, Y, Z, K, M, N = TAU
    return (
        X / mass + m2 * m6 - m3 * m5 + P(1, 5) - P(2, 4),
        Y / mass + m3 * m4 - m1 * m6 + P(2, 3) - P(0, 5),
        Z / mass + m1 * m5 - m2 * m4 + P(0, 4) - P(1, 3),
        K / Ix + (Iy - Iz) / Ix * m5 * m6 + (Iy - Iz) / Ix * P(4, 5),
        M / Iy + (Iz - Ix) / Iy * m4 * m6 + (Iz - Ix) / Iy * P(3, 5),
        N / Ix + (Ix - Iy) / Iz * m4 * m5 + (Ix - Iy) / Iz * P(3, 4),
    )


def paper_eq8() -> tuple[sp.Expr, ...]:
    """Eq. 8 of the paper AS PRINTED: the diagonal B11..B66 of dP/dt (additive noise)."""
    m1, m2, m3, m4, m5, m6 = MU
    g1, g2, g3, g4, g5, g6 = GAMMA
    return (
        2 * (P(0, 1) * m6 - P(0, 2) * m5 - P(0, 4) * m3 + P(0, 5) * m2) + g1**2,
        2 * (-P(0, 1) * m6 + P(1, 2) * m4 + P(1, 3) * m3 - P(1, 5) * m1) + g2**2,
        2 * (P(0, 2) * m5 - P(1, 2) * m4 - P(2, 3) * m2 + P(2, 4) * m1) + g3**2,
        2 * (Iy - Iz) / Ix * (P(3, 4) * m6 + P(3, 5) * m5) + g4**2,
        2 * (Iz - Ix) / Iy * (P(3, 4) * m6 + P(4, 5) * m4) + g5**2,
        2 * (Ix - Iy) / Iz * (P(3, 5) * m5 + P(4, 5) * m4) + g6**2,
    )


#: The mixed diffusion terms printed in eq. 4 (Fokker–Planck) and eq. A.3 (backward
#: operator), transcribed as ((coefficient indices), (derivative indices)), 1-based:
#: the term g_a g_b ∂²/∂x_c∂x_d is ((a, b), (c, d)). With b = diag(g) none belongs there
#: (SPEC §3, erratum 2); note also that several printed index pairs disagree.
PAPER_MIXED_TERMS: dict[str, tuple[tuple[tuple[int, int], tuple[int, int]], ...]] = {
    "eq. 4": (
        ((1, 2), (1, 2)), ((1, 3), (1, 3)), ((1, 4), (1, 4)), ((1, 5), (2, 3)),
        ((2, 4), (2, 4)), ((2, 5), (2, 5)), ((2, 6), (2, 6)), ((3, 4), (3, 4)),
        ((3, 5), (3, 5)), ((4, 6), (3, 6)), ((5, 6), (5, 6)),
    ),
    "eq. A.3": (
        ((1, 2), (1, 2)), ((1, 3), (1, 3)), ((1, 4), (2, 4)), ((1, 5), (2, 5)),
        ((1, 6), (1, 6)), ((2, 3), (2, 3)), ((2, 6), (2, 6)), ((3, 4), (3, 6)),
        ((4, 5), (4, 5)), ((4, 6), (4, 6)), ((5, 6), (5, 6)),
    ),
}


@dataclass(frozen=True)
class EntryComparison:
    """One entry of eq. 7 or eq. 8: the derivation against the paper as printed.

    Attributes:
        equation: ``"eq. 7"`` or ``"eq. 8"``.
        entry: ``"A1"``..``"A6"`` or ``"B11"``..``"B66"``.
        derived: the derived expression.
        printed: the paper's expression, or None where the paper gives none.
        difference: printed - derived, simplified (None where nothing is printed).
    """

    equation: str
    entry: str
    derived: sp.Expr
    printed: sp.Expr | None
    difference: sp.Expr | None

    @property
    def agrees(self) -> bool | None:
        return None if self.difference is None else self.difference == 0


@lru_cache(maxsize=1)
def compare_with_paper() -> tuple[EntryComparison, ...]:
    """Compare the derivation (additive noise) with eq. 7 and eq. 8 as printed.

    Returns one :class:`EntryComparison` per entry: A1..A6 of eq. 7, then the 21 entries
    B_ij (i ≤ j) of eq. 5b, of which the paper prints only the diagonal (eq. 8).
    """
    eqs = derive_moment_equations(False)
    out = []
    for i, printed in enumerate(paper_eq7()):
        d = eqs.dmean[i]
        out.append(EntryComparison("eq. 7", f"A{i + 1}", d, printed,
                                   sp.simplify(sp.expand(printed - d))))
    diag = paper_eq8()
    for i in range(STATE_DIM):
        for j in range(i, STATE_DIM):
            d = eqs.dcov[i, j]
            if i == j:
                out.append(EntryComparison("eq. 8", f"B{i + 1}{j + 1}", d, diag[i],
                                           sp.simplify(sp.expand(diag[i] - d))))
            else:
                out.append(EntryComparison("eq. 8", f"B{i + 1}{j + 1}", d, None, None))
    return tuple(out)


def mixed_term_findings() -> list[str]:
    """Erratum 2, derived: what the mixed terms of eq. 4 / A.3 would add, and why not.

    From b = diag(g), b bᵀ = diag(g²): the derived dP_ij/dt (i ≠ j) contains no noise
    term at all. Applied to φ = x_c x_d, a printed term g_a g_b ∂²/∂x_c∂x_d would add
    g_a g_b to dP_cd/dt (a rank-one b bᵀ = g gᵀ would add g_c g_d to every pair).
    """
    eqs = derive_moment_equations(False)
    noise_free_offdiag = all(
        not (eqs.dcov[i, j].free_symbols & set(GAMMA))
        for i in range(STATE_DIM) for j in range(STATE_DIM) if i != j)
    lines = [
        "b = diag(g1..g6) gives b bᵀ = diag(g²); the derived off-diagonal dP_ij/dt "
        + ("contain no noise term." if noise_free_offdiag else "CONTAIN NOISE TERMS (!)")
    ]
    for where, terms in PAPER_MIXED_TERMS.items():
        mism = [t for t in terms if set(t[0]) != set(t[1])]
        pairs = {tuple(sorted(t[1])) for t in terms}
        missing = [p for p in itertools.combinations(range(1, 7), 2) if p not in pairs]
        lines.append(
            f"{where} prints {len(terms)} mixed terms g_a g_b ∂²/∂x_c∂x_d (none belongs "
            f"there); {len(mism)} with (a,b) ≠ (c,d): "
            + ", ".join(f"g{a}g{b} ∂x{c}∂x{d}" for (a, b), (c, d) in mism)
            + "; pairs (c,d) never printed: "
            + ", ".join(f"({c},{d})" for c, d in missing)
        )
    return lines


# ------------------------------------------------------------------- Fokker–Planck


def divergence() -> sp.Expr:
    """Σ_i ∂a_i/∂x_i of the drift: identically 0 (SPEC §1)."""
    a = drift_symbolic()
    return sp.simplify(sum(sp.diff(a[i], X_VARS[i]) for i in range(STATE_DIM)))


def fokker_planck(p: sp.Expr | None = None, force_proportional: bool = False) -> sp.Expr:
    """The Fokker–Planck operator L p as the formal adjoint of L' (eq. A.1, A.2).

    Each term c ∂^α of L' has the adjoint φ ↦ (-1)^|α| ∂^α(c φ), so
    L p = -Σ ∂(a_i p)/∂x_i + ½ Σ ∂²((b bᵀ)_ij p)/∂x_i∂x_j (eq. 4, without the mixed terms
    of erratum 2). ``p`` defaults to an unspecified function p(x1..x6).
    """
    if p is None:
        p = sp.Function("p")(*X_VARS)
    a = drift_symbolic()
    b = diffusion_symbolic(force_proportional)
    D = b * b.T
    out = -sum(sp.diff(a[i] * p, X_VARS[i]) for i in range(STATE_DIM))
    for i in range(STATE_DIM):
        for j in range(STATE_DIM):
            if D[i, j] != 0:
                out += sp.Rational(1, 2) * sp.diff(D[i, j] * p, X_VARS[i], X_VARS[j])
    return sp.expand(out)


def fokker_planck_reduced(p: sp.Expr | None = None) -> sp.Expr:
    """-a·∇p + ½ Σ g_i² ∂²p/∂x_i² (SPEC §1's form, valid because ∇·a = 0)."""
    if p is None:
        p = sp.Function("p")(*X_VARS)
    a = drift_symbolic()
    return sp.expand(-sum(a[i] * sp.diff(p, X_VARS[i]) for i in range(STATE_DIM))
                     + sum(GAMMA[i] ** 2 / 2 * sp.diff(p, X_VARS[i], 2)
                           for i in range(STATE_DIM)))


# ------------------------------------------------------------------------ printing

_LATEX_NAMES = {
    **{MU[i]: rf"\langle x_{i + 1} \rangle" for i in range(STATE_DIM)},
    **{s: f"P_{{{s.name[1:]}}}" for s in P_UPPER},
    **{GAMMA[i]: rf"\gamma_{i + 1}" for i in range(STATE_DIM)},
    **{g: rf"\gamma_{{{g.name[1:]}}}" for g in GAMMA_REL},
    Ix: "I_x", Iy: "I_y", Iz: "I_z",
}
_GENS = (*TAU, *P_UPPER, *MU, *GAMMA, *GAMMA_REL)
_NTAU, _NP, _NMU = len(TAU), len(P_UPPER), len(MU)
#: The Euler coefficients of eq. 2, printed in the paper's cyclic form.
_RATIOS = (
    ((Iy - Iz) / Ix, "(Iy - Iz)/Ix", r"\frac{I_y - I_z}{I_x}"),
    ((Iz - Ix) / Iy, "(Iz - Ix)/Iy", r"\frac{I_z - I_x}{I_y}"),
    ((Ix - Iy) / Iz, "(Ix - Iy)/Iz", r"\frac{I_x - I_y}{I_z}"),
)


def _mono_str(monom: tuple[int, ...], latex: bool) -> str:
    parts = []
    for sym, e in zip(_GENS, monom):
        if e == 0:
            continue
        name = sp.latex(sym, symbol_names=_LATEX_NAMES) if latex else sym.name
        parts.append(name if e == 1 else (f"{name}^{{{e}}}" if latex else f"{name}^{e}"))
    return (" " if latex else "*").join(parts)


@lru_cache(maxsize=4096)
def _split_coef(c: sp.Expr, latex: bool) -> tuple[int, str, str]:
    """A coefficient as (sign, key, text); ``key`` identifies it up to sign.

    Multiples of the Euler coefficients print as the paper does, e.g. ``2*(Iz - Ix)/Iy``,
    and 1/m, 1/Ix, … as a division (returned with text starting with "/").
    """
    c = sp.factor(c)
    for ratio, text, tex in _RATIOS:
        q = sp.cancel(c / ratio)
        if q.is_Rational:
            sign = -1 if q < 0 else 1
            q = abs(q)
            t = tex if latex else text
            return sign, text + str(q), t if q == 1 else (
                f"{sp.latex(q)} {t}" if latex else f"{q}*{t}")
    sign = 1
    if c.could_extract_minus_sign():
        sign, c = -1, -c
    num, den = sp.fraction(c)
    if num == 1 and den != 1:
        return sign, sp.srepr(c), "/" + (sp.latex(den, symbol_names=_LATEX_NAMES)
                                         if latex else sp.sstr(den).replace("**", "^"))
    if c == 1:
        return sign, "1", ""
    text = sp.latex(c, symbol_names=_LATEX_NAMES) if latex else sp.sstr(c).replace("**", "^")
    if not latex and isinstance(c, sp.Add):
        text = f"({text})"
    return sign, sp.srepr(c), text


def _apply(coef: str, body: str, latex: bool) -> str:
    if not coef:
        return body
    if coef.startswith("/"):
        return rf"\frac{{{body}}}{{{coef[1:]}}}" if latex else f"{body}/{coef[1:]}"
    return f"{coef} {body}" if latex else f"{coef}*{body}"


def format_expression(expr: sp.Expr, latex: bool = False) -> str:
    """Readable form of a derived expression, grouped like the paper's eq. 7–8.

    Terms are ordered: forces, then terms in means and covariances (products of means
    first; grouped under a common factor, e.g. ``2*(P12*<x6> - P13*<x5> + …)`` or
    ``(Iy - Iz)/Ix*(<x5>*<x6> + P56)``), then noise.
    """
    expr = sp.expand(expr)
    if expr == 0:
        return "0"
    poly = sp.Poly(expr, *_GENS)

    def group(monom: tuple[int, ...]) -> int:
        if any(monom[_NTAU + _NP + _NMU:]):
            return 2
        if any(monom[:_NTAU]):
            return 0
        return 1

    def key(term: tuple[tuple[int, ...], sp.Expr]) -> tuple[object, ...]:
        monom = term[0]
        return (group(monom), sum(monom[_NTAU:_NTAU + _NP]), [-v for v in monom])

    blocks: list[list[object]] = []  # [group, key, coef text, [(sign, monomial)]]
    for monom, coeff in sorted(poly.terms(), key=key):
        sign, ckey, ctext = _split_coef(coeff, latex)
        g = group(monom)
        for blk in blocks:
            if g == 1 and blk[0] == g and blk[1] == ckey:
                blk[3].append((sign, _mono_str(monom, latex)))
                break
        else:
            blocks.append([g, ckey, ctext, [(sign, _mono_str(monom, latex))]])

    def join(items: list[tuple[int, str]]) -> str:
        out = ("-" if items[0][0] < 0 else "") + items[0][1]
        for sign, m in items[1:]:
            out += (" - " if sign < 0 else " + ") + m
        return out

    out = ""
    for k, (_g, _key, ctext, items) in enumerate(blocks):
        if len(items) == 1:
            sign, m = items[0]
            body = _apply(ctext, m, latex) if m else ctext.lstrip("/")
        elif not ctext:
            sign, body = 1, join(items)
        else:
            sign, inner = 1, join(items)
            body = _apply(ctext, rf"\left({inner}\right)" if latex else f"({inner})", latex)
        if k == 0:
            out = ("-" if sign < 0 else "") + body
        elif body.startswith("-"):
            out += " - " + body[1:]
        else:
            out += (" - " if sign < 0 else " + ") + body
    return out


def render_equations(which: str = "all", latex: bool = False,
                     force_proportional: bool = False) -> str:
    """The derived eq. 7 (``mean``) and the full eq. 8 (``cov``, all 21 entries) as text."""
    if which not in ("mean", "cov", "all"):
        raise ValueError(f"which must be 'mean', 'cov' or 'all', got {which!r}")
    eqs = derive_moment_equations(force_proportional)
    lines = []
    if which in ("mean", "all"):
        lines.append("Mean, eq. 5a/7 (d<x_i>/dt = A_i), derived from L' x_i (exact):")
        for i in range(STATE_DIM):
            rhs = format_expression(eqs.dmean[i], latex)
            lines.append(rf"  \frac{{d\langle x_{i + 1}\rangle}}{{dt}} = {rhs}" if latex
                         else f"  d<x{i + 1}>/dt = {rhs}")
    if which in ("cov", "all"):
        if lines:
            lines.append("")
        lines.append("Covariance, eq. 5b/8 (dP_ij/dt = B_ij, all 21 entries), derived from "
                     "L'(x_i x_j) with Gaussian closure:")
        for i in range(STATE_DIM):
            for j in range(i, STATE_DIM):
                rhs = format_expression(eqs.dcov[i, j], latex)
                lines.append(rf"  \frac{{dP_{{{i + 1}{j + 1}}}}}{{dt}} = {rhs}" if latex
                             else f"  dP{i + 1}{j + 1}/dt = {rhs}")
    return "\n".join(lines)


def render_comparison(latex: bool = False) -> str:
    """The derivation against eq. 7/8 as printed, naming the errata of SPEC §3."""
    lines = ["Comparison with the paper's eq. 7 and eq. 8 as printed:"]
    for c in compare_with_paper():
        if c.printed is None:
            continue
        if c.agrees:
            lines.append(f"  {c.equation} {c.entry}: agrees with the derivation")
        else:
            printed_terms = set(sp.Add.make_args(sp.expand(c.printed)))
            derived_terms = set(sp.Add.make_args(sp.expand(c.derived)))
            only_p = sp.Add(*(printed_terms - derived_terms))
            only_d = sp.Add(*(derived_terms - printed_terms))
            lines.append(f"  {c.equation} {c.entry}: DIFFERS: printed has "
                         f"{format_expression(only_p, latex)} where the derivation has "
                         f"{format_expression(only_d, latex)}")
            lines.append(f"      printed: {format_expression(c.printed, latex)}")
            lines.append(f"      derived: {format_expression(c.derived, latex)}")
            if c.entry == "A6":
                lines.append("      -> SPEC §3 erratum 1: N/I_x must be N/I_z")
    missing = [c.entry for c in compare_with_paper() if c.printed is None]
    lines.append(f"  eq. 8 prints only the diagonal; the {len(missing)} off-diagonal "
                 f"entries {', '.join(missing)} follow from 5b (SPEC §3 erratum 3; "
                 "shown by `auv-gym derive --which cov`)")
    lines.append("Mixed diffusion terms (SPEC §3 erratum 2):")
    lines.extend(f"  {s}" for s in mixed_term_findings())
    div = divergence()
    lines.append(f"Divergence of the drift Σ ∂a_i/∂x_i = {div} (SPEC §1): the Fokker–Planck "
                 "operator, the adjoint of L', is -a·∇p + ½ Σ g_i² ∂²p/∂x_i²")
    return "\n".join(lines)
