"""Intrusive Galerkin projection of a random polynomial model (the paper's Eq. 7, second
route): for ``m a + sum_mn a_mn(xi) x^m v^n = f(t)`` whose physical coefficients are a
polynomial chaos in one germ, expand the response x(t, xi) = sum_p x_p(t) psi_p(xi),
project the equation of motion on each psi_p and integrate the coupled deterministic
system for the modes x_p(t).

The nonlinear terms are projected with the germ's Gauss rule (pseudo-spectral Galerkin):
with Q nodes the projection is exact for integrands of degree 2Q - 1, and the default Q
covers a cubic restoring force of the response's degree times the coefficients' degree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .exceptions import InvalidArgumentError
from .loads import Load
from .pce import ChaosBasis, PolynomialChaos

__all__ = ["galerkin", "GalerkinResult"]


@dataclass(frozen=True, eq=False)
class GalerkinResult:
    """Response modes x_p(t) (P + 1, T) on ``basis``, with the implied mean and std."""

    t: np.ndarray
    modes: np.ndarray
    velocity_modes: np.ndarray
    basis: ChaosBasis

    @property
    def mean(self) -> np.ndarray:
        return self.modes[0]

    @property
    def std(self) -> np.ndarray:
        norms = self.basis.norms()
        return np.sqrt(np.einsum("pt,p->t", self.modes[1:] ** 2, norms[1:]))


def galerkin(
    coefficients: PolynomialChaos,
    order: tuple[int, int],
    load: Load,
    *,
    degree: int = 4,
    mass: float = 1.0,
    duration: float = 5.0,
    dt: float = 0.01,
    n_quadrature: int | None = None,
    rtol: float = 1e-10,
) -> GalerkinResult:
    """Integrate the Galerkin system of a random polynomial model.

    Parameters
    ----------
    coefficients : PolynomialChaos
        A one-germ expansion of the flattened physical coefficients a_mn (columns
        m * (J + 1) + n), e.g. ``pce.regress(xi, ensemble.physical.reshape(n, -1), basis)``.
    order : (I, J)
        Orders of the polynomial model in x and v.
    degree : int
        Degree P of the response expansion.
    """
    b = coefficients.basis
    if b.dim != 1:
        raise InvalidArgumentError(f"invalid coefficients: the Galerkin route takes one germ, got {b.dim}")
    ox, ov = order
    c = np.asarray(coefficients.coefficients)
    if c.ndim != 2 or c.shape[1] != (ox + 1) * (ov + 1):
        raise InvalidArgumentError(f"invalid coefficients: need {(ox + 1) * (ov + 1)} columns for orders {order}, got shape {c.shape}")
    fam = b.families[0]
    resp = ChaosBasis((fam,), degree)
    q = n_quadrature or min(fam.max_degree + 1, (degree * (ox + ov) + b.degree + degree) // 2 + 2)
    nodes, weights = fam.gauss(q)
    psi = resp.evaluate(nodes)  # (Q, P + 1)
    a_nodes = b.evaluate(nodes) @ c  # (Q, n_coef): a_mn at each node
    norms = resp.norms()
    proj = (psi * weights[:, None]).T / norms[:, None]  # (P + 1, Q)
    P1 = degree + 1
    mx = np.arange(ox + 1)
    nv = np.arange(ov + 1)
    A = a_nodes.reshape(q, ox + 1, ov + 1)

    def rhs(t, y):
        xm, vm = y[:P1], y[P1:]
        xk, vk = psi @ xm, psi @ vm
        r = np.einsum("kmn,km,kn->k", A, xk[:, None] ** mx, vk[:, None] ** nv)
        rp = proj @ r
        f = np.zeros(P1)
        f[0] = float(load.force(np.array([t]))[0])
        return np.concatenate([vm, (f - rp) / mass])

    t_eval = np.arange(int(np.floor(duration / dt + 1e-9)) + 1) * dt
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), np.zeros(2 * P1), method="DOP853", t_eval=t_eval, rtol=rtol, atol=1e-14)
    if not sol.success:
        raise InvalidArgumentError(f"invalid model: the Galerkin system could not be integrated ({sol.message})")
    return GalerkinResult(sol.t, sol.y[:P1], sol.y[P1:], resp)
