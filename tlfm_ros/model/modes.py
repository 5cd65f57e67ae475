"""Clamped-mass assumed modes of one flexible link (Euler-Bernoulli beam).

The link is clamped at the hub (φ(0) = φ'(0) = 0) and carries a tip mass M_L and tip inertia
J_L, so the tip conditions are EI φ''(ℓ) = ω² J_L φ'(ℓ) and EI φ'''(ℓ) = −ω² M_L φ(ℓ), with
φ = A (sin βx − sinh βx) + B (cos βx − cosh βx) and β⁴ = ω² ρ / EI (the paper prints
β = ω² ρ / EI, a misprint). Shapes are normalised so that
∫ρ φ_j φ_k dx + M_L φ_j(ℓ) φ_k(ℓ) + J_L φ'_j(ℓ) φ'_k(ℓ) = m δ_jk, m = ρ ℓ.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

_QUAD_POINTS = 400


@lru_cache(maxsize=None)
def _gauss_legendre(points):
    """Gauss-Legendre nodes and weights on [-1, 1], computed once (a 400x400 eigenproblem)."""
    x, w = np.polynomial.legendre.leggauss(points)
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def frequency_determinant(beta_l, length, rho, tip_mass, tip_inertia):
    """det F(β) of the tip boundary conditions, divided by cosh βℓ to stay finite.

    Parameters are the dimensionless βℓ and the link data (m, kg/m, kg, kg m²). Its roots are
    the clamped-mass eigenvalues; it equals the frequency equation of docs/model.md up to sign.
    """
    b = beta_l / length
    s, c = np.sin(beta_l), np.cos(beta_l)
    th, sech = np.tanh(beta_l), 1.0 / np.cosh(beta_l)
    j = b ** 3 * tip_inertia / rho
    m = b * tip_mass / rho
    # Rows: EI φ'' − ω² J φ' = 0 and EI φ''' + ω² M φ = 0 at x = ℓ, divided by cosh βℓ.
    f11 = -(s * sech + th) - j * (c * sech - 1.0)
    f12 = -(c * sech + 1.0) + j * (s * sech + th)
    f21 = -(c * sech + 1.0) + m * (s * sech - th)
    f22 = (s * sech - th) + m * (c * sech - 1.0)
    return f11 * f22 - f12 * f21


@dataclass(frozen=True)
class ClampedMassModes:
    """Mode shapes, frequencies and the integrals the arm dynamics need, for one link.

    Attributes
    ----------
    omega : (n,) natural angular frequencies (rad/s), ascending.
    beta : (n,) wavenumbers β (1/m).
    coeff : (n, 2) shape coefficients (A, B) of the normalised shapes.
    """

    length: float
    EI: float
    rho: float
    tip_mass: float
    tip_inertia: float
    beta: np.ndarray
    omega: np.ndarray
    coeff: np.ndarray

    @property
    def n(self) -> int:
        return len(self.omega)

    @property
    def modal_mass(self) -> float:
        """The normalised modal mass m = ρℓ (kg)."""
        return self.rho * self.length

    def shape(self, x, derivative=0):
        """φ_k^(d)(x) for every mode: array (n, len(x)), x in metres."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        bx = np.outer(self.beta, x)
        s, c, sh, ch = np.sin(bx), np.cos(bx), np.sinh(bx), np.cosh(bx)
        basis = [  # (sin − sinh, cos − cosh) and their derivatives / β^d
            (s - sh, c - ch), (c - ch, -s - sh), (-s - sh, -c - ch), (-c - ch, s - sh),
        ][derivative]
        a, b = self.coeff[:, :1], self.coeff[:, 1:]
        return (self.beta[:, None] ** derivative) * (a * basis[0] + b * basis[1])

    def _quadrature(self):
        x, wq = _gauss_legendre(_QUAD_POINTS)
        return 0.5 * self.length * (x + 1.0), 0.5 * self.length * wq

    def integrals(self) -> dict:
        """∫ρφ, ∫ρxφ, ∫ρφφᵀ, ∫EIφ''φ''ᵀ over the link, and φ(ℓ), φ'(ℓ), φ''(0)."""
        x, wq = self._quadrature()
        phi, phi2 = self.shape(x), self.shape(x, 2)
        return {
            "v": self.rho * phi @ wq,
            "w": self.rho * phi @ (wq * x),
            "Phi": self.rho * (phi * wq) @ phi.T,
            "K": self.EI * (phi2 * wq) @ phi2.T,
            "tip": self.shape(self.length)[:, 0],
            "tip_slope": self.shape(self.length, 1)[:, 0],
            "root_curvature": self.shape(0.0, 2)[:, 0],
        }


def _bisect(f, lo, hi, xtol=1e-14, max_halvings=200):
    """The root of ``f`` in each bracket [lo_i, hi_i] (one sign change in each), all brackets
    halved at once until every one is narrower than ``xtol``. numpy only: scipy.optimize takes
    ≈ 0.8 s to import, paid by every process that builds the model (plant, controllers)."""
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    f_lo = f(lo)
    for _ in range(max_halvings):
        if np.all(hi - lo <= xtol):
            break
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        right = np.sign(f_mid) == np.sign(f_lo)   # the sign changes in [mid, hi]
        lo, f_lo = np.where(right, mid, lo), np.where(right, f_mid, f_lo)
        hi = np.where(right, hi, mid)
    return 0.5 * (lo + hi)


def _roots(length, rho, tip_mass, tip_inertia, n_modes, grid=2000):
    f = lambda bl: frequency_determinant(bl, length, rho, tip_mass, tip_inertia)  # noqa: E731
    hi = 4.0
    while hi < 1e4:
        g = np.linspace(1e-6, hi, grid * int(hi / 4.0))
        vals = f(g)
        idx = np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]
        # The determinant is smooth (rows divided by cosh βℓ), so every sign change is a root.
        if len(idx) >= n_modes:
            return _bisect(f, g[idx[:n_modes]], g[idx[:n_modes] + 1])
        hi *= 2.0
    raise ValueError(f"clamped-mass modes: fewer than {n_modes} roots of the frequency equation "
                     f"below beta*l = {hi:g}")


def clamped_mass_modes(length, EI, rho, tip_mass=0.0, tip_inertia=0.0, n_modes=2):
    """Solve the clamped-mass eigenproblem of one link.

    Parameters
    ----------
    length : float, link length ℓ (m).
    EI : float, flexural rigidity (N m²).
    rho : float, linear density (kg/m).
    tip_mass, tip_inertia : float, load at the tip (kg, kg m²).
    n_modes : int, number of modes kept.

    Returns
    -------
    ClampedMassModes, whose ``omega`` is ascending (rad/s).
    """
    bl = _roots(length, rho, tip_mass, tip_inertia, n_modes)
    beta = bl / length
    omega = beta ** 2 * np.sqrt(EI / rho)
    coeff = np.empty((n_modes, 2))
    for k, b in enumerate(beta):
        s, c, sh, ch = np.sin(b * length), np.cos(b * length), np.sinh(b * length), np.cosh(b * length)
        j = b ** 3 * tip_inertia / rho
        f11 = -(s + sh) - j * (c - ch)
        f12 = -(c + ch) + j * (s + sh)
        coeff[k] = (f12, -f11) if abs(f11) + abs(f12) > 0 else (1.0, 0.0)
        coeff[k] /= np.linalg.norm(coeff[k])
    raw = ClampedMassModes(length, EI, rho, tip_mass, tip_inertia, beta, omega, coeff)
    # Normalise: generalised mass including the tip load equals ρℓ; tip displacement positive.
    ints = raw.integrals()
    tip, slope = ints["tip"], ints["tip_slope"]
    gen = np.diag(ints["Phi"]) + tip_mass * tip ** 2 + tip_inertia * slope ** 2
    scale = np.sqrt(rho * length / gen) * np.sign(tip + (tip == 0))
    return ClampedMassModes(length, EI, rho, tip_mass, tip_inertia, beta, omega,
                            coeff * scale[:, None])
