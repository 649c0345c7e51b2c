"""Hermite-function basis of the exact Fokker–Planck solver (:mod:`auv_gym.fokker_planck`).

Multiplication by ξ and ∂/∂ξ as exact sparse ladder operators, and the moments of a field
read off its coefficients (SPEC §8's quadratures in the frame coordinates).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse

from auv_gym.dynamics import Array

__all__ = ["HermiteBasis"]


class HermiteBasis:
    """Hermite functions ψ_α(ξ) = h_α0(ξ0) h_α1(ξ1) h_α2(ξ2) φ(ξ) of total degree ≤ deg.

    ``h_n = He_n / √n!`` (orthonormal probabilists' Hermite polynomials), φ the standard
    normal density. A field is ``ũ = Σ_α a_α ψ_α``, so ``a_α = ∫ ũ h_α``: ``a_0`` is the
    mass, ``a_{e_j}`` the first moment ``∫ ξ_j ũ``, ``a_{e_j+e_k}`` (j ≠ k) and
    ``(√2 a_{2e_j} + a_0)`` the second moments. In this basis multiplication by ξ_j and
    ∂/∂ξ_j are ladder operators, exact and sparse:

        ξ ψ_n = √(n+1) ψ_{n+1} + √n ψ_{n-1},      ∂ψ_n/∂ξ = -√(n+1) ψ_{n+1}.

    The operators are built on the set of degree ≤ deg + 3 (the largest degree the
    quadratic velocity and the second derivatives reach from degree ≤ deg), so the rows of
    degree ≤ deg of every product are exact (a Galerkin projection).
    """

    def __init__(self, deg: int) -> None:
        self.deg = deg
        top = deg + 3
        alphas = [(a, b, d - a - b) for d in range(top + 1) for a in range(d, -1, -1)
                  for b in range(d - a, -1, -1)]
        self.alphas = np.array(alphas, dtype=np.int64)
        self.index = {a: i for i, a in enumerate(alphas)}
        self.size_e = len(alphas)
        self.size = int(np.sum(self.alphas.sum(axis=1) <= deg))
        X, D = [], []
        for j in range(3):
            rx, cx, vx, rd, cd, vd = [], [], [], [], [], []
            for i, a in enumerate(alphas):
                up = list(a)
                up[j] += 1
                k = self.index.get(tuple(up))
                if k is not None:
                    rx.append(k), cx.append(i), vx.append(math.sqrt(a[j] + 1))
                    rd.append(k), cd.append(i), vd.append(-math.sqrt(a[j] + 1))
                if a[j] > 0:
                    dn = list(a)
                    dn[j] -= 1
                    rx.append(self.index[tuple(dn)]), cx.append(i), vx.append(math.sqrt(a[j]))
            n = self.size_e
            X.append(sparse.csr_matrix((vx, (rx, cx)), shape=(n, n)))
            D.append(sparse.csr_matrix((vd, (rd, cd)), shape=(n, n)))
        self.X = X
        self.Xs = sparse.vstack(X, format="csr")  # (3 nE, nE): all three at once
        self.Ds = sparse.vstack(D, format="csr")
        self.Dh = sparse.hstack(D, format="csr")  # (nE, 3 nE): Σ_j D_j V_j at once
        e = [self.index[(1, 0, 0)], self.index[(0, 1, 0)], self.index[(0, 0, 1)]]
        self.i1 = np.array(e)
        self.i2 = np.empty((3, 3), dtype=np.int64)
        for j in range(3):
            for k in range(3):
                a = [0, 0, 0]
                a[j] += 1
                a[k] += 1
                self.i2[j, k] = self.index[tuple(a)]
        self._t3 = self._third_tables()

    def second_moments(self, a: Array) -> Array:
        """∫ ξ_j ξ_k ũ from coefficients a (size, ...) → (3, 3, ...)."""
        out = a[self.i2]
        for j in range(3):
            out[j, j] = math.sqrt(2.0) * a[self.i2[j, j]] + a[0]
        return out

    def third_moments(self, a: Array) -> Array:
        """∫ ξ_i ξ_j ξ_k ũ from coefficients a (size,) → (3, 3, 3).

        ξ³ = √6 h_3 + 3 h_1, ξ_j² ξ_k = (√2 h_2(ξ_j) + 1) h_1(ξ_k), ξ_1 ξ_2 ξ_3 = h_1 h_1 h_1
        (index tables built once, :meth:`_third_tables`).
        """
        i3, c3, j3, d3 = self._t3
        return (c3 * a[i3] + d3 * a[j3]).reshape(3, 3, 3)

    def _third_tables(self) -> tuple[Array, Array, Array, Array]:
        i3, c3, j3, d3 = [], [], [], []
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    al = [0, 0, 0]
                    for c in (i, j, k):
                        al[c] += 1
                    i3.append(self.index[tuple(al)])
                    if 3 in al:
                        c = al.index(3)
                        c3.append(math.sqrt(6.0)), j3.append(self.i1[c]), d3.append(3.0)
                    elif 2 in al:
                        other = al.index(1)
                        c3.append(math.sqrt(2.0)), j3.append(self.i1[other]), d3.append(1.0)
                    else:
                        c3.append(1.0), j3.append(0), d3.append(0.0)
        return (np.array(i3), np.array(c3), np.array(j3), np.array(d3))

    def evaluate(self, a: Array, xi: Array) -> Array:
        """Σ_α a_α ψ_α on the grid xi³; a of shape (size, F) → (F, n, n, n)."""
        n = xi.size
        H = np.empty((self.deg + 1, n))  # h_k(xi)
        H[0] = 1.0
        if self.deg >= 1:
            H[1] = xi
        for k in range(1, self.deg):
            H[k + 1] = (xi * H[k] - math.sqrt(k) * H[k - 1]) / math.sqrt(k + 1)
        al = self.alphas[: self.size]
        out = np.zeros((a.shape[1], n, n, n))
        # group by (α0, α1): Σ_α2 a h_α2(ξ2), then outer products
        for a0 in range(self.deg + 1):
            for a1 in range(self.deg + 1 - a0):
                sel = np.nonzero((al[:, 0] == a0) & (al[:, 1] == a1))[0]
                if sel.size == 0:
                    continue
                z = a[sel].T @ H[al[sel, 2]]  # (F, n)
                out += (H[a0][None, :, None, None] * H[a1][None, None, :, None]
                        * z[:, None, None, :])
        phi = np.exp(-0.5 * xi * xi) / math.sqrt(2.0 * math.pi)
        return out * (phi[:, None, None] * phi[None, :, None] * phi[None, None, :])
