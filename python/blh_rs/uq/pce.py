"""Polynomial chaos of the uncertain model (docs/theory/pce.md, the paper's Eqs. 4-7).

A random quantity C(xi) (an identified coefficient, x_RMS, or x(t) at every t) is
expanded on orthogonal polynomials of the standardized germ xi = (p - mu) / sigma of the
random parameters, where mu and sigma are the mean and standard deviation of the Gaussian
*before* truncation:

    C(xi) = sum_alpha C_alpha psi_alpha(xi),    C_alpha = <C psi_alpha> / <psi_alpha^2>.

Families (one per germ):

- :meth:`OrthogonalFamily.truncated_normal`: the exact orthogonal polynomials of the
  standard normal truncated to [a, b] (the measure actually sampled), from their
  three-term recurrence computed by the discretized Stieltjes procedure on a 400-point
  Gauss-Legendre rule of the truncated density; its Gauss rule by Golub-Welsch. The default.
- :meth:`OrthogonalFamily.hermite`: probabilists' Hermite He_n (the paper's choice);
  <He_n^2> = n! under N(0, 1). Only nearly orthogonal under the truncated measure.

Several germs combine as products over a total-degree multi-index set
(``<psi_alpha^2> = prod_k <psi_{alpha_k}^2>``). Polynomials are monic by default;
``orthonormal=True`` scales them to unit norm.

Coefficients, three ways: :func:`project` (Eq. 5 as a Monte Carlo sample mean),
:func:`regress` (least squares, with the leave-one-out error), and :func:`nisp`
(non-intrusive spectral projection on Gauss nodes of the germ: the engine simulates and
fits only at the nodes). Targets may be scalars (n,) or whole histories (n, T): one
factorization serves every column.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from .._arrays import as_count
from ..distributions import TruncatedNormal
from ..ensemble import EnsembleCase, EnsembleResult, run_ensemble
from ..exceptions import InvalidArgumentError
from ..params import PARAMETER_NAMES

__all__ = [
    "MAX_DEGREE",
    "ChaosBasis",
    "Germ",
    "OrthogonalFamily",
    "PolynomialChaos",
    "germ",
    "nisp",
    "project",
    "regress",
    "target_values",
]

#: Highest polynomial degree accepted (recurrences of the truncated measure stay accurate).
MAX_DEGREE = 20
_DISCRETIZATION = 400
_UPPER_CUTOFF = 12.0  # standard-normal tail mass beyond 12 is 2e-33


@dataclass(frozen=True)
class OrthogonalFamily:
    """Monic orthogonal polynomials of one germ's probability measure, defined by their
    recurrence psi_{k+1} = (x - alpha_k) psi_k - beta_k psi_{k-1} (beta_0 = 1)."""

    name: str
    alpha: np.ndarray
    beta: np.ndarray
    lower: float = -math.inf
    upper: float = math.inf

    @classmethod
    def hermite(cls, max_degree: int = MAX_DEGREE) -> OrthogonalFamily:
        """Probabilists' Hermite He_n, orthogonal under N(0, 1)."""
        max_degree = as_count("max_degree", max_degree, minimum=0, maximum=MAX_DEGREE)
        k = np.arange(max_degree + 2, dtype=float)
        beta = k.copy()
        beta[0] = 1.0
        return cls("hermite", np.zeros(max_degree + 2), beta)

    @classmethod
    def truncated_normal(
        cls, lower: float = -math.inf, upper: float = math.inf, max_degree: int = MAX_DEGREE
    ) -> OrthogonalFamily:
        """Orthogonal polynomials of the standard normal truncated to [lower, upper]."""
        if not lower < upper:
            raise InvalidArgumentError(f"invalid lower = {lower}: must be below upper = {upper}")
        max_degree = as_count("max_degree", max_degree, minimum=0, maximum=MAX_DEGREE)
        return _truncated_normal_family(float(lower), float(upper), max_degree)

    def _replace_name(self, name):
        return OrthogonalFamily(name, self.alpha, self.beta, self.lower, self.upper)

    @property
    def max_degree(self) -> int:
        return len(self.alpha) - 2

    def norms(self, degree: int) -> np.ndarray:
        """<psi_k^2> for k = 0..degree (monic polynomials, probability measure)."""
        return np.cumprod(self.beta[: degree + 1])

    def evaluate(self, x, degree: int) -> np.ndarray:
        """psi_0..psi_degree at x: shape (len(x), degree + 1)."""
        x = np.asarray(x, dtype=float)
        out = np.empty((x.shape[0], degree + 1))
        out[:, 0] = 1.0
        if degree >= 1:
            out[:, 1] = x - self.alpha[0]
        for k in range(1, degree):
            out[:, k + 1] = (x - self.alpha[k]) * out[:, k] - self.beta[k] * out[:, k - 1]
        return out

    def gauss(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The n-point Gauss rule of the measure (Golub-Welsch): nodes, weights (sum 1)."""
        if not 1 <= n <= self.max_degree + 1:
            raise InvalidArgumentError(f"invalid n = {n}: number of Gauss nodes must be in [1, {self.max_degree + 1}]")
        off = np.sqrt(self.beta[1:n])
        jacobi = np.diag(self.alpha[:n]) + np.diag(off, 1) + np.diag(off, -1)
        nodes, vecs = np.linalg.eigh(jacobi)
        return nodes, vecs[0] ** 2


#: Largest deviation from the identity of a family's normalized Gram matrix.
ORTHOGONALITY_TOLERANCE = 1e-6


def _check_orthogonal(family: OrthogonalFamily, degree: int) -> None:
    """Refuses a family whose polynomials are not orthogonal to ORTHOGONALITY_TOLERANCE up
    to ``degree`` under its own measure, measured by an independent 2000-point
    Gauss-Legendre rule (not the recurrence's own quadrature)."""
    err = _orthogonality_error(
        family.name, family.alpha.tobytes(), family.beta.tobytes(), family.lower, family.upper, degree
    )
    if not err <= ORTHOGONALITY_TOLERANCE:
        raise InvalidArgumentError(
            f"invalid degree = {degree}: the {family.name} polynomials lose orthogonality ({err:.1e} > "
            f"{ORTHOGONALITY_TOLERANCE:.0e}) at this degree; lower the degree",
            parameter="degree",
        )


@functools.lru_cache(maxsize=256)
def _orthogonality_error(name, alpha, beta, lower, upper, degree) -> float:
    fam = OrthogonalFamily(name, np.frombuffer(alpha), np.frombuffer(beta), lower, upper)
    a, b = max(lower, -_UPPER_CUTOFF - 4.0), min(upper, _UPPER_CUTOFF + 4.0)
    t, w = _legendre_rule(2000)
    x = 0.5 * (b - a) * t + 0.5 * (b + a)
    w = 0.5 * (b - a) * w * np.exp(-0.5 * x * x)
    w = w / w.sum()
    psi = fam.evaluate(x, degree) / np.sqrt(fam.norms(degree))
    gram = (psi.T * w) @ psi
    return float(np.abs(gram - np.eye(degree + 1)).max())


@functools.lru_cache(maxsize=64)
def _truncated_normal_family(lower: float, upper: float, max_degree: int) -> OrthogonalFamily:
    if math.isinf(lower) and math.isinf(upper):
        return OrthogonalFamily.hermite(max_degree)._replace_name("truncated_normal")
    a = max(lower, -_UPPER_CUTOFF)
    b = min(upper, _UPPER_CUTOFF)
    t, w = _legendre_rule(_DISCRETIZATION)
    x = 0.5 * (b - a) * t + 0.5 * (b + a)
    w = 0.5 * (b - a) * w * np.exp(-0.5 * x * x)
    w = w / w.sum()
    alpha, beta = _stieltjes(x, w, max_degree + 2)
    for arr in (alpha, beta):
        arr.setflags(write=False)
    return OrthogonalFamily("truncated_normal", alpha, beta, lower, upper)


#: Gauss-Legendre rules shipped with the package (nodes_n, weights_n): the ones this
#: module uses, as scipy.special.roots_legendre (scipy 1.17.1) gives them, which takes
#: 0.2 s for these two. tests/test_pce.py checks them against scipy and their exactness.
LEGENDRE_RULES_FILE = "data/gauss_legendre.npz"


@functools.lru_cache(maxsize=4)
def _legendre_rule(n: int):
    """The n-point Gauss-Legendre rule on [-1, 1]: nodes and weights, ascending."""
    from importlib import resources

    with resources.files("blh_rs").joinpath(LEGENDRE_RULES_FILE).open("rb") as f, np.load(f) as rules:
        if f"nodes_{n}" in rules:
            return rules[f"nodes_{n}"], rules[f"weights_{n}"]
    from scipy.special import roots_legendre

    return roots_legendre(n)


def _stieltjes(x, w, n):
    """Discretized Stieltjes procedure: recurrence coefficients of sum_i w_i delta(x_i)."""
    alpha = np.zeros(n)
    beta = np.zeros(n)
    p_prev = np.zeros_like(x)
    p = np.ones_like(x)
    norm_prev = 1.0
    beta[0] = 1.0
    for k in range(n):
        norm = np.sum(w * p * p)
        alpha[k] = np.sum(w * x * p * p) / norm
        if k > 0:
            beta[k] = norm / norm_prev
        p_next = (x - alpha[k]) * p - (beta[k] if k > 0 else 0.0) * p_prev
        p_prev, p, norm_prev = p, p_next, norm
    return alpha, beta


def total_degree_indices(dim: int, degree: int) -> np.ndarray:
    """Multi-indices with ``|alpha|`` <= degree, graded (by total degree, then reverse lexicographic)."""
    out = []
    for total in range(degree + 1):
        for combo in itertools.combinations_with_replacement(range(dim), total):
            a = [0] * dim
            for c in combo:
                a[c] += 1
            out.append(a)
    return np.array(out, dtype=int).reshape(-1, dim)


@dataclass(frozen=True, eq=False)
class ChaosBasis:
    """Products of 1-D families over a total-degree multi-index set."""

    families: tuple
    degree: int
    orthonormal: bool = False
    indices: np.ndarray = field(default=None)

    def __post_init__(self):
        if (
            isinstance(self.degree, bool)
            or not isinstance(self.degree, (int, np.integer))
            or not 0 <= self.degree <= MAX_DEGREE
        ):
            raise InvalidArgumentError(f"invalid degree = {self.degree!r}: must be an integer in [0, {MAX_DEGREE}]")
        if not self.families:
            raise InvalidArgumentError("invalid families: need at least one germ")
        if self.indices is None:
            object.__setattr__(self, "indices", total_degree_indices(len(self.families), int(self.degree)))
        for f in self.families:
            _check_orthogonal(f, int(self.degree))

    @property
    def dim(self) -> int:
        return len(self.families)

    @property
    def size(self) -> int:
        return self.indices.shape[0]

    def norms(self) -> np.ndarray:
        """<psi_alpha^2> per term (1 when orthonormal)."""
        if self.orthonormal:
            return np.ones(self.size)
        n1 = [f.norms(self.degree) for f in self.families]
        return np.prod([n1[k][self.indices[:, k]] for k in range(self.dim)], axis=0)

    def evaluate(self, xi) -> np.ndarray:
        """Design matrix Psi[i, alpha] = psi_alpha(xi_i), xi of shape (n, dim) or (n,)."""
        xi = np.asarray(xi, dtype=float)
        if xi.ndim == 1:
            xi = xi[:, None]
        if xi.shape[1] != self.dim:
            raise InvalidArgumentError(f"invalid xi: must have {self.dim} columns (one per germ), got shape {xi.shape}")
        one_d = [f.evaluate(xi[:, k], self.degree) for k, f in enumerate(self.families)]
        if self.orthonormal:
            one_d = [v / np.sqrt(f.norms(self.degree)) for v, f in zip(one_d, self.families)]
        psi = np.ones((xi.shape[0], self.size))
        for k in range(self.dim):
            psi *= one_d[k][:, self.indices[:, k]]
        return psi


@dataclass(frozen=True, eq=False)
class PolynomialChaos:
    """An expansion C(xi) = sum_alpha coefficients[alpha] psi_alpha(xi).

    ``coefficients`` has shape (P,) for a scalar target or (P, T) for a history.
    """

    basis: ChaosBasis
    coefficients: np.ndarray
    method: str
    n_evaluations: int
    #: leave-one-out error (regression only): mean squared LOO residual / variance of the data
    loo_error: np.ndarray | float | None = None
    germ: Germ | None = None
    #: condition number of the normalized regression design (1 when the samples resolve
    #: the basis exactly); None for other methods
    design_condition: float | None = None

    @property
    def measure_matches(self) -> bool:
        """True if the basis is orthogonal under the germ's sampled measure (the moments
        and Sobol indices then come from the coefficients); False for a Hermite basis on a
        truncated germ, whose moments are computed by quadrature of the sampled measure."""
        if self.germ is None:
            return True
        return all(
            (f.lower, f.upper) == (lo, hi)
            or (math.isinf(f.lower) and math.isinf(f.upper) and lo < -_UPPER_CUTOFF and hi > _UPPER_CUTOFF)
            for f, lo, hi in zip(self.basis.families, self.germ.lower, self.germ.upper)
        )

    def _sampled_moments(self):
        """(mean, variance) under the germ's sampled (truncated) measure, by a tensor Gauss
        rule exact for the squared expansion."""
        fams = self.germ.families("truncated")
        n = self.basis.degree + 1
        rules = [f.gauss(n) for f in fams]
        grids = np.meshgrid(*[r[0] for r in rules], indexing="ij")
        weights = np.prod(np.meshgrid(*[r[1] for r in rules], indexing="ij"), axis=0).ravel()
        xi = np.column_stack([g.ravel() for g in grids])
        values = self(xi)
        mean = np.tensordot(weights, values, axes=1)
        var = np.tensordot(weights, (values - mean) ** 2, axes=1)
        return mean, var

    def __call__(self, xi) -> np.ndarray:
        return self.basis.evaluate(xi) @ self.coefficients

    @property
    def mean(self):
        """The mean under the sampled measure."""
        if not self.measure_matches:
            return self._sampled_moments()[0]
        return self.coefficients[0]

    def _contributions(self) -> np.ndarray:
        norms = self.basis.norms()
        c = self.coefficients
        return (c.T**2 * norms).T if c.ndim > 1 else c**2 * norms

    @property
    def variance(self):
        """The variance under the sampled measure."""
        if not self.measure_matches:
            return self._sampled_moments()[1]
        return self._contributions()[1:].sum(axis=0)

    def _require_orthogonal(self, what: str) -> None:
        if not self.measure_matches:
            raise InvalidArgumentError(
                f"invalid basis: {what} come from the coefficients only for a basis orthogonal under the sampled "
                "measure; this Hermite basis is orthogonal under the untruncated N(0, 1); use basis='truncated'",
                parameter="basis",
            )

    @property
    def std(self):
        return np.sqrt(self.variance)

    def sobol_first(self) -> np.ndarray:
        """First-order Sobol indices S_k, shape (dim,) (or (dim, T))."""
        self._require_orthogonal("Sobol indices")
        d = self._contributions()
        idx = self.basis.indices
        only = [(idx[:, k] > 0) & (idx.sum(axis=1) == idx[:, k]) for k in range(self.basis.dim)]
        return np.array([d[m].sum(axis=0) for m in only]) / self.variance

    def sobol_total(self) -> np.ndarray:
        """Total Sobol indices T_k, shape (dim,) (or (dim, T))."""
        self._require_orthogonal("Sobol indices")
        d = self._contributions()
        idx = self.basis.indices
        return np.array([d[idx[:, k] > 0].sum(axis=0) for k in range(self.basis.dim)]) / self.variance

    def sample(self, n: int, *, seed: int = 0) -> np.ndarray:
        """Values of the expansion at n germ samples drawn from the germ's measure."""
        if self.germ is None:
            raise InvalidArgumentError("this expansion has no germ attached; evaluate it with pce(xi)")
        return self(self.germ.sample(n, seed=seed))

    def pdf(self, grid, *, n: int = 100_000, seed: int = 0) -> np.ndarray:
        """The PDF implied by the expansion on ``grid`` (Gaussian KDE of n samples)."""
        return gaussian_kde(self.sample(n, seed=seed), np.asarray(grid, dtype=float))


def gaussian_kde(samples, grid, *, n_threads: int = 0) -> np.ndarray:
    """The Gaussian kernel density estimate of 1-D ``samples`` on ``grid``, with Scott's
    bandwidth std(samples, ddof=1) n^(-1/5): scipy.stats.gaussian_kde(samples)(grid) to
    rounding (about 1e-15 relative: the kernel's exponential is the Rust core's own,
    within 1 ulp, the same bits on every machine, and the sums run in another order),
    computed on ``n_threads`` threads (0: all cores)."""
    samples = np.asarray(samples, dtype=float).ravel()
    grid = np.asarray(grid, dtype=float).ravel()
    if samples.size < 2:
        raise InvalidArgumentError(f"invalid samples: need at least 2 values, got {samples.size}")
    h = samples.std(ddof=1) * samples.size**-0.2
    if not h > 0.0:
        raise InvalidArgumentError(f"invalid samples: their standard deviation is {h}, so there is no bandwidth")
    return _core.gaussian_kde(
        samples, grid, bandwidth=float(h), n_threads=as_count("n_threads", n_threads, maximum=4096)
    )


@dataclass(frozen=True)
class Germ:
    """The standardized random inputs of a case: xi_k = (p_k - mean_k) / std_k with the
    Gaussian's mean and std before truncation, and their truncation bounds."""

    names: tuple
    mean: tuple
    std: tuple
    lower: tuple
    upper: tuple

    @property
    def dim(self) -> int:
        return len(self.names)

    def families(self, kind: str = "truncated") -> tuple:
        if kind == "truncated":
            return tuple(OrthogonalFamily.truncated_normal(lo, hi) for lo, hi in zip(self.lower, self.upper))
        if kind == "hermite":
            return tuple(OrthogonalFamily.hermite() for _ in self.names)
        raise InvalidArgumentError(f"invalid basis = {kind!r}: must be 'truncated' or 'hermite'")

    def from_params(self, params: np.ndarray) -> np.ndarray:
        """xi (n, dim) from an ensemble's (n, 6) parameter array."""
        cols = [PARAMETER_NAMES.index(n) for n in self.names]
        return (np.asarray(params)[:, cols] - np.array(self.mean)) / np.array(self.std)

    def to_params(self, xi: np.ndarray, base) -> np.ndarray:
        """(n, 6) parameter sets for germ points xi (n, dim) around the base parameters."""
        xi = np.atleast_2d(xi)
        out = np.tile(base.as_array(), (xi.shape[0], 1))
        for k, n in enumerate(self.names):
            out[:, PARAMETER_NAMES.index(n)] = self.mean[k] + self.std[k] * xi[:, k]
        return out

    def sample(self, n: int, *, seed: int = 0) -> np.ndarray:
        """n draws of the germ from its (truncated) measure (numpy Generator, for
        resampling an expansion; the Monte Carlo ensembles use the Rust streams): the
        draws of ``scipy.stats.truncnorm.rvs(lo, hi, size=n, random_state=rng)``, column
        by column, to rounding (tested)."""
        rng = np.random.default_rng(seed)
        return np.column_stack(
            [_truncated_normal_ppf(rng.uniform(size=n), lo, hi) for lo, hi in zip(self.lower, self.upper)]
        )


def _truncated_normal_ppf(q, a: float, b: float) -> np.ndarray:
    """The quantiles q of the standard normal truncated to [a, b], in log space so that
    far tails keep their accuracy: Phi(x) = Phi(a) + q (Phi(b) - Phi(a)) solved for x from
    the tail the quantile lies in; the formulas of ``scipy.stats.truncnorm.ppf``, in the
    Rust core (``blh::normal_tails``): within 4e-16 of 40-digit values, and of scipy's to
    rounding (1e-14 of max(|x|, 1), tested to bounds [-40, -38]), without importing scipy."""
    q = np.ascontiguousarray(q, dtype=float)
    return _core.truncated_normal_quantiles(q.ravel(), float(a), float(b)).reshape(q.shape)


def germ(case: EnsembleCase) -> Germ:
    """The germ of a case whose random parameters are (truncated) normals."""
    names, mean, std, lower, upper = [], [], [], [], []
    for name, d in case.random.items():
        if not isinstance(d, TruncatedNormal):
            raise InvalidArgumentError(
                f"invalid case: parameter {name} is {type(d).__name__}; the Gaussian germ needs TruncatedNormal"
            )
        names.append(name)
        mean.append(d.mean)
        std.append(d.std)
        lo, hi = d.germ_bounds
        lower.append(lo)
        upper.append(hi)
    return Germ(tuple(names), tuple(mean), tuple(std), tuple(lower), tuple(upper))


def _basis(g: Germ, degree: int, basis: str, orthonormal: bool) -> ChaosBasis:
    return ChaosBasis(g.families(basis), degree, orthonormal)


def _xi_values(xi, values, *, check_values: bool = True):
    """Germ samples and values with the rows of failed samples (non-finite) left out.
    With ``check_values=False`` only xi is screened (the caller screens its result)."""
    xi = np.asarray(xi, dtype=float)
    if xi.ndim == 1:
        xi = xi[:, None]
    values = np.asarray(values, dtype=float)
    if values.shape[0] != xi.shape[0]:
        raise InvalidArgumentError(f"invalid values: {values.shape[0]} rows for {xi.shape[0]} germ samples")
    keep = np.isfinite(xi).all(axis=1)
    if check_values:
        keep &= np.isfinite(values.reshape(values.shape[0], -1).sum(axis=1))
    if keep.all():  # no copy of a large history array in the common case
        return xi, values, 0
    return xi[keep], values[keep], int((~keep).sum())


def project(xi, values, basis: ChaosBasis, *, germ_: Germ | None = None) -> PolynomialChaos:
    """Eq. 5 as a sample mean: C_alpha = mean(C psi_alpha(xi)) / <psi_alpha^2>.
    Rows with non-finite values (failed samples) are left out."""
    xi, values, _ = _xi_values(xi, values)
    psi = basis.evaluate(xi)
    coef = (psi.T @ values) / xi.shape[0]
    coef = (coef.T / basis.norms()).T
    return PolynomialChaos(basis, coef, "projection", xi.shape[0], None, germ_)


def regress(xi, values, basis: ChaosBasis, *, germ_: Germ | None = None, loo: bool = True) -> PolynomialChaos:
    """Least-squares coefficients (one QR for every column of ``values``), with the
    leave-one-out error mean((e_i / (1 - h_i))^2) / var(values) per column when ``loo``
    (it costs a second pass over the data, as much as the fit itself). Rows with
    non-finite values (failed samples) are left out."""
    xi, values, _ = _xi_values(xi, values, check_values=False)
    fit = _regress(xi, values, basis, germ_, loo)
    if np.all(np.isfinite(fit.coefficients)):
        return fit
    # a NaN row poisons every column it touches: screen the rows and fit again
    xi, values, _ = _xi_values(xi, values)
    return _regress(xi, values, basis, germ_, loo)


#: Largest condition number of a regression's normalized design (Psi^T Psi / n in the
#: orthonormal scale, the identity for a design that resolves the basis) that is accepted.
MAX_DESIGN_CONDITION = 1e4


class _Design:
    """Germ points and a basis, equal (and hashed) by their bytes: the key of
    :func:`_factored_design`."""

    def __init__(self, xi: np.ndarray, basis: ChaosBasis):
        self.xi, self.basis = xi, basis
        self.key = (
            int(basis.degree),
            bool(basis.orthonormal),
            basis.indices.tobytes(),
            tuple((f.name, f.alpha.tobytes(), f.beta.tobytes(), f.lower, f.upper) for f in basis.families),
            xi.shape,
            np.ascontiguousarray(xi).tobytes(),
        )

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, _Design) and self.key == other.key


@functools.lru_cache(maxsize=8)
def _factored_design(design: _Design) -> tuple[float, np.ndarray, np.ndarray]:
    """The normalized design's condition and the economic QR of Psi(xi), kept for the last
    few designs: a study regresses several targets, and several degrees, on the same
    samples (the same bits as computing them again)."""
    psi = design.basis.evaluate(design.xi)
    n, p = psi.shape
    if n <= p:
        raise InvalidArgumentError(
            f"invalid degree = {design.basis.degree}: {n} usable samples for {p} expansion terms (need more "
            f"than {p}); lower the degree or use more samples",
            parameter="degree",
        )
    scale = np.sqrt(design.basis.norms())
    cond = float(np.linalg.cond((psi.T @ psi) / n / np.outer(scale, scale)))
    q, r = np.linalg.qr(psi, mode="reduced")
    for arr in (q, r):
        arr.setflags(write=False)
    return cond, q, r


def _back_substitution(r: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x with r x = y for an upper-triangular r (p, p) and y (p,) or (p, m)."""
    x = np.array(y, dtype=float)
    for i in range(r.shape[0] - 1, -1, -1):
        x[i] -= r[i, i + 1 :] @ x[i + 1 :]
        x[i] /= r[i, i]
    return x


def _regress(xi, values, basis, germ_, loo):
    # the samples must resolve the basis: with too few for the degree the fit interpolates
    # while its implied variance (sum c^2 <psi^2>) is carried by terms the data never saw
    cond, q, r = _factored_design(_Design(xi, basis))
    n, p = q.shape
    if not cond <= MAX_DESIGN_CONDITION:
        raise InvalidArgumentError(
            f"invalid degree = {basis.degree}: {n} samples do not resolve the {p}-term basis (normalized design "
            f"condition {cond:.1e} > {MAX_DESIGN_CONDITION:.0e}); lower the degree or use more samples",
            parameter="degree",
        )
    d = np.abs(np.diag(r))
    if np.min(d) <= n * np.finfo(float).eps * np.max(d):
        raise InvalidArgumentError(
            f"invalid basis: the {p}-term design is rank deficient for these samples; lower the degree"
        )
    qty = q.T @ values
    coef = _back_substitution(r, qty)
    loo_error = None
    if loo:
        resid = q @ qty
        np.subtract(values, resid, out=resid)
        h = np.einsum("ij,ij->i", q, q)
        resid /= (1.0 - h).reshape((-1,) + (1,) * (resid.ndim - 1))
        press = np.einsum("i...,i...->...", resid, resid) / n
        loo_error = press / np.maximum(values.var(axis=0), np.finfo(float).tiny)
    return PolynomialChaos(basis, coef, "regression", n, loo_error, germ_, design_condition=cond)


def target_values(result: EnsembleResult, target: str) -> np.ndarray:
    """Per-sample values of a named target: "x_rms", "r_rms", "v_rms", "eps", "nmse",
    "aIJ" (physical power series), "a'IJ" (normalized), "CIJ" (Chebyshev), or a history
    "x(t)", "r(t)", "v(t)" (needs sink="records"). Failed samples are NaN."""
    if target in result.summaries:
        return result.summaries[target]
    if target in ("eps", "nmse"):
        return getattr(result, target)
    if target.endswith("(t)"):
        q = target[:-3]
        if result.records is None or q not in result.records:
            raise InvalidArgumentError(f"invalid target {target!r}: needs an ensemble run with sink='records'")
        return result.records[q]
    forms = {"a": "physical", "a'": "normalized", "C": "chebyshev"}
    for prefix in ("a'", "a", "C"):
        rest = target[len(prefix) :]
        if target.startswith(prefix) and len(rest) == 2 and rest.isdigit():
            if result.order is None:
                raise InvalidArgumentError(f"invalid target {target!r}: the ensemble has no fit", parameter="target")
            i, j = int(rest[0]), int(rest[1])
            if i > result.order[0] or j > result.order[1]:
                raise InvalidArgumentError(
                    f"invalid target {target!r}: the fit's orders are {result.order}, so i <= {result.order[0]} "
                    f"and j <= {result.order[1]}",
                    parameter="target",
                )
            return result.coefficient(i, j, form=forms[prefix])
    raise InvalidArgumentError(
        f"invalid target {target!r}: use x_rms, r_rms, v_rms, eps, nmse, aIJ, a'IJ, CIJ, x(t), r(t), v(t)"
    )


def from_ensemble(
    case: EnsembleCase,
    result: EnsembleResult,
    target: str,
    *,
    degree: int = 4,
    method: str = "regression",
    basis: str = "truncated",
    orthonormal: bool = False,
) -> PolynomialChaos:
    """Expansion of a target of a Monte Carlo ensemble by projection or regression.
    Samples whose status is not ok are left out (their count is n - n_evaluations)."""
    g = germ(case)
    b = _basis(g, degree, basis, orthonormal)
    values = target_values(result, target)
    xi = g.from_params(result.params)
    ok = result.ok
    if method == "projection":
        return project(xi[ok], values[ok], b, germ_=g)
    if method == "regression":
        return regress(xi[ok], values[ok], b, germ_=g)
    raise InvalidArgumentError(f"invalid method = {method!r}: must be 'projection' or 'regression'")


def nisp(
    case: EnsembleCase,
    target: str,
    *,
    degree: int = 4,
    n_nodes: int | None = None,
    basis: str = "truncated",
    orthonormal: bool = False,
    load=None,
    duration: float = 5.0,
    dt: float = 0.01,
    order=(3, 3),
    n_threads: int = 0,
) -> tuple[PolynomialChaos, EnsembleResult]:
    """Non-intrusive spectral projection on a tensor Gauss grid of the germ (up to 3 germs):
    the engine simulates and fits only at the nodes, C_alpha = sum_k w_k C(xi_k) psi_alpha(xi_k) / <psi_alpha^2>.
    Nodes outside a parameter's support (e.g. Gauss-Hermite at CV 0.5) are refused.
    Returns the expansion and the ensemble run at the nodes."""
    g = germ(case)
    degree = as_count("degree", degree, minimum=0, maximum=MAX_DEGREE)
    # fewer nodes than degree + 1 cannot integrate the degree-2p products exactly
    n_nodes = (
        degree + 1 if n_nodes is None else as_count("n_nodes", n_nodes, minimum=degree + 1, maximum=MAX_DEGREE + 1)
    )
    b = _basis(g, degree, basis, orthonormal)
    grid, weights = gauss_grid(g, b, n_nodes, basis)
    params = g.to_params(grid, case.base)
    sink = "records" if target.endswith("(t)") else "summaries"
    res = run_ensemble(params, load, duration=duration, dt=dt, order=order, sink=sink, n_threads=n_threads)
    if not res.ok.all():
        bad = np.flatnonzero(~res.ok)
        raise InvalidArgumentError(
            f"invalid case: the simulation or fit failed at {bad.size} Gauss nodes ({res.messages[bad[0]]})"
        )
    return spectral_projection(b, g, grid, weights, target_values(res, target)), res


def gauss_grid(g: Germ, b: ChaosBasis, n_nodes: int, basis: str = "truncated") -> tuple[np.ndarray, np.ndarray]:
    """The tensor Gauss grid (n_nodes per germ, up to 3 germs) of the basis's families and
    its weights; nodes outside a parameter's support are refused."""
    if g.dim > 3:
        raise InvalidArgumentError(f"invalid case: {g.dim} germs; tensor grids are offered for up to 3")
    rules = [f.gauss(n_nodes) for f in b.families]
    for k, (nodes, _) in enumerate(rules):
        lo, hi = g.lower[k], g.upper[k]
        bad = nodes[(nodes < lo) | (nodes > hi)]
        if bad.size:
            p = g.mean[k] + g.std[k] * bad[0]
            raise InvalidArgumentError(
                f"invalid basis = {basis!r}: the {n_nodes}-point Gauss node xi = {bad[0]:.3f} maps to {g.names[k]} = {p:.4g}, "
                f"outside its support [{g.mean[k] + g.std[k] * lo:.4g}, {g.mean[k] + g.std[k] * hi:.4g}]; use basis='truncated'"
            )
    grid = np.array(list(itertools.product(*[r[0] for r in rules])))
    weights = np.prod(np.array(list(itertools.product(*[r[1] for r in rules]))), axis=1)
    return grid, weights


def spectral_projection(b: ChaosBasis, g: Germ, grid, weights, values) -> PolynomialChaos:
    """C_alpha = sum_k w_k C(xi_k) psi_alpha(xi_k) / <psi_alpha^2> from values at the nodes."""
    psi = b.evaluate(grid)
    coef = (psi.T * weights) @ np.asarray(values, dtype=float)
    coef = (coef.T / b.norms()).T
    return PolynomialChaos(b, coef, "nisp", grid.shape[0], None, g)
