"""The Sedov-Taylor blast wave: exact similarity solution for planar, cylindrical and spherical symmetry.

Energy E0 is released at the origin at t = 0 in gas of uniform density rho0 at rest with p = 0; a shock runs out
to r2(t) = (E0 / (alpha rho0))^(1/(j+2)) t^(2/(j+2)) = xi0 (E0 t^2 / rho0)^(1/(j+2)), xi0 = alpha^(-1/(j+2)).
Behind it rho = rho2 g, u = u2 f, p = p2 h, with the strong-shock state rho2 = (gamma+1)/(gamma-1) rho0,
u2 = 2 U / (gamma+1), p2 = 2 rho0 U^2 / (gamma+1), U = dr2/dt, and f, g, h, lambda = r / r2 given in closed form
as functions of the similarity velocity V (u = V r / t), after Kamm & Timmes, "On efficient generation of
numerically robust Sedov solutions", LA-UR-07-2849 (2007), the standard case (v2 < v*) with omega = 0 (uniform
rho0). E0 is the energy in r < r2 per unit area of the half-space x > 0 (j = 1; the convention of Kamm & Timmes
and ExactPack, so the full slab holds 2 E0), per unit length (j = 2), or in total (j = 3):
    E0 = alpha rho0 r2^(j+2) / t^2,  alpha = A_j (I1 / 2 + I2 / (gamma - 1)),  A_1 = 1, A_2 = 2 pi, A_3 = 4 pi,
    I1 = (gamma+1)/(gamma-1) int_0^1 lambda^(j+1) g V^2 dlambda,
    I2 = 8 / ((j+2)^2 (gamma+1)) int_0^1 lambda^(j-1) h dlambda.
Robustness: near the centre lambda ~ (V - v0)^(-a2) with -a2 ~ 0.1, so V - v0 underflows double precision long
before lambda does (lambda = 1e-3 needs V - v0 ~ 1e-28). We therefore parametrise by s = ln x2 (x2 is
proportional to V - v0), in which ln lambda is nearly linear: bisection in s inverts lambda(s) = r / r2 down to
lambda ~ 1e-30, and the energy integrals are smooth Gauss-Legendre quadratures in s.

Computed here (tests/scenes/test_sedov.py) for gamma = 1.4: alpha = 0.538743 (planar), 0.984074 (cylindrical),
0.851072 (spherical); for gamma = 5/3, spherical: 0.493590 (xi0 = 1.151666). Published: 0.851072 is the energy
that puts the spherical shock at r = 1 at t = 1 (Kamm & Timmes' quad-precision value, ExactPack's standard
case); ExactPack's planar and cylindrical standard energies 0.0673185 and 0.311357 put the shock at 0.5 and 0.75
(0.49994 and 0.749994 here); Kamm & Timmes' Table 4 gives I1 = 0.197928, 0.0654053, 0.0296269 (planar,
cylindrical, spherical; here 0.1979278, 0.06540531, 0.02962688) and, from double-precision quadrature,
alpha = 0.851060 (spherical); xi0 = 1.15167 for gamma = 5/3 is the commonly quoted value (1 / alpha = 2.026).
With the full slab's energy instead, the planar constant is 2 x 0.538743 = 1.0775.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

AREA = {1: 1.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
"""A_j: the measure of the unit 'sphere' in the energy integral (j = 1: one side of the symmetry plane)."""

_S_MIN = -700.0
"""Lower end of s = ln x2 (x2 = e^-700 ~ 1e-304): lambda(s) is below ~1e-30 there for 1 < gamma <= 3."""


@dataclass(frozen=True)
class SedovFunctions:
    """The similarity functions of one (gamma, j), standard case, omega = 0."""

    gamma: float
    j: int

    def __post_init__(self):
        g, j = self.gamma, self.j
        if j not in AREA:
            raise ValueError(f"Sedov: j must be 1, 2 or 3, got {j}")
        if not g > 1.0 or abs(g - 2.0) < 1e-6:
            raise ValueError(f"physics.gamma: the Sedov solution needs gamma > 1 and gamma != 2, got {g}")
        if not self.v2 < 2.0 / ((g - 1.0) * j + 2.0):
            raise ValueError(f"physics.gamma: gamma = {g} is not the standard Sedov case for j = {j}")

    # -- constants (Kamm & Timmes 2007, eqs. for the standard case, omega = 0) -----------------------------

    @property
    def xg2(self) -> float:
        return self.j + 2.0

    @property
    def v0(self) -> float:
        """V at the centre."""
        return 2.0 / (self.xg2 * self.gamma)

    @property
    def v2(self) -> float:
        """V just behind the shock."""
        return 4.0 / (self.xg2 * (self.gamma + 1.0))

    @cached_property
    def exponents(self) -> tuple[float, float, float, float, float, float]:
        g, j, xg2 = self.gamma, self.j, self.xg2
        denom2 = 2.0 * (g - 1.0) + j
        denom3 = j * (2.0 - g)
        a0 = 2.0 / xg2
        a2 = -(g - 1.0) / denom2
        a1 = xg2 * g / (2.0 + j * (g - 1.0)) * (2.0 * j * (2.0 - g) / (g * xg2**2) - a2)
        a3 = j / denom2
        a4 = xg2 * j * a1 / denom3
        a5 = -2.0 * j / denom3
        return a0, a1, a2, a3, a4, a5

    @property
    def _d(self) -> float:
        g, j, xg2 = self.gamma, self.j, self.xg2
        return xg2 * (g + 1.0) / (xg2 * (g + 1.0) - 2.0 * (2.0 + j * (g - 1.0)))

    def _logs(self, v: np.ndarray, log_x2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g, j, xg2 = self.gamma, self.j, self.xg2
        ln_x1 = np.log(0.25 * xg2 * (g + 1.0) * v)
        ln_x3 = np.log(self._d * (1.0 - 0.5 * (2.0 + j * (g - 1.0)) * v))
        ln_x4 = np.log((g + 1.0) / (g - 1.0) * (1.0 - 0.5 * xg2 * v))
        a0, a1, a2, a3, a4, a5 = self.exponents
        ln_lam = -a0 * ln_x1 - a2 * log_x2 - a1 * ln_x3
        ln_g = a3 * log_x2 + a4 * ln_x3 + a5 * ln_x4
        ln_h = a0 * j * ln_x1 + (a4 - 2.0 * a1) * ln_x3 + (1.0 + a5) * ln_x4
        return ln_lam, ln_x1 + ln_lam, ln_g, ln_h

    def of_s(self, s: np.ndarray) -> tuple[np.ndarray, ...]:
        """(V, lambda, f, g, h) at s = ln x2 <= 0, x2 = (gamma+1)/(gamma-1) (V / v0 - 1)."""
        s = np.asarray(s, dtype=float)
        g = self.gamma
        v = self.v0 * (1.0 + (g - 1.0) / (g + 1.0) * np.exp(s))
        ln_lam, ln_f, ln_g, ln_h = self._logs(v, s)
        return v, np.exp(ln_lam), np.exp(ln_f), np.exp(ln_g), np.exp(ln_h)

    def of_v(self, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """(lambda, f, g, h) at similarity velocities v0 < V <= v2 (the form of Kamm & Timmes' tables)."""
        v = np.asarray(v, dtype=float)
        g = self.gamma
        s = np.log((g + 1.0) / (g - 1.0) * (v / self.v0 - 1.0))
        return self.of_s(s)[1:]

    def dlog_lambda_ds(self, s: np.ndarray) -> np.ndarray:
        """d ln(lambda) / ds, analytic (dV/ds = V - v0)."""
        g, j = self.gamma, self.j
        v = self.v0 * (1.0 + (g - 1.0) / (g + 1.0) * np.exp(s))
        a0, a1, a2, *_ = self.exponents
        b = 0.5 * (2.0 + j * (g - 1.0))
        x3 = self._d * (1.0 - b * v)
        return -a2 - a0 * (v - self.v0) / v + a1 * self._d * b * (v - self.v0) / x3

    def s_of_lambda(self, lam: np.ndarray, iterations: int = 80) -> np.ndarray:
        """Invert lambda(s) for 0 < lambda <= 1 (bisection on [_S_MIN, 0]; lambda is increasing in s)."""
        target = np.log(np.clip(np.asarray(lam, dtype=float), 1e-300, 1.0))
        lo = np.full(target.shape, _S_MIN)
        hi = np.zeros(target.shape)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            g = self.gamma
            v = self.v0 * (1.0 + (g - 1.0) / (g + 1.0) * np.exp(mid))
            below = self._logs(v, mid)[0] < target
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return 0.5 * (lo + hi)

    # -- energy integral ------------------------------------------------------------------------------------

    @cached_property
    def integrals(self) -> tuple[float, float]:
        """(I1, I2) of the energy integral, by Gauss-Legendre in s (64 panels of 16 nodes)."""
        g, j = self.gamma, self.j
        a2 = self.exponents[2]
        s_lo = 50.0 / a2  # lambda ~ e^-50 there: the integrands are ~ lambda^j, negligible below
        edges = np.linspace(s_lo, 0.0, 65)
        x, w = np.polynomial.legendre.leggauss(16)
        mid, half = 0.5 * (edges[1:] + edges[:-1]), 0.5 * (edges[1:] - edges[:-1])
        s = (mid[:, None] + half[:, None] * x[None, :]).ravel()
        weights = (half[:, None] * w[None, :]).ravel()
        v, lam, _, gg, hh = self.of_s(s)
        dlam = lam * self.dlog_lambda_ds(s) * weights
        i1 = (g + 1.0) / (g - 1.0) * np.sum(lam ** (j + 1) * gg * v**2 * dlam)
        i2 = 8.0 / (self.xg2**2 * (g + 1.0)) * np.sum(lam ** (j - 1) * hh * dlam)
        return float(i1), float(i2)

    @cached_property
    def alpha(self) -> float:
        """E0 = alpha rho0 r2^(j+2) / t^2."""
        i1, i2 = self.integrals
        return AREA[self.j] * (0.5 * i1 + i2 / (self.gamma - 1.0))


def sedov_alpha(gamma: float, j: int) -> float:
    """The energy constant alpha(gamma, j) (see the module docstring for the E0 convention)."""
    return SedovFunctions(gamma, j).alpha


@dataclass(frozen=True)
class SedovShock:
    """Shock radius and speed, and the strong-shock state just behind it."""

    radius: float
    speed: float
    rho: float
    u: float
    p: float


def sedov_shock(t: float, gamma: float, j: int, e0: float, rho0: float = 1.0) -> SedovShock:
    """The shock at time t > 0: r2 = (E0 / (alpha rho0))^(1/(j+2)) t^(2/(j+2)) and the state behind it."""
    xg2 = j + 2.0
    r2 = (e0 / (sedov_alpha(gamma, j) * rho0)) ** (1.0 / xg2) * t ** (2.0 / xg2)
    us = 2.0 / xg2 * r2 / t
    return SedovShock(
        r2, us, (gamma + 1.0) / (gamma - 1.0) * rho0, 2.0 * us / (gamma + 1.0), 2.0 * rho0 * us**2 / (gamma + 1.0)
    )


def sedov_solution(
    r: np.ndarray, t: float, gamma: float, j: int, e0: float, rho0: float = 1.0, p0: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rho, radial velocity, p) at radii r >= 0 and time t > 0. Ahead of the shock (rho0, 0, p0); behind it the
    p0 = 0 solution (a small ambient p0 changes it by O(p0 / p2))."""
    r = np.abs(np.asarray(r, dtype=float))
    fn = SedovFunctions(gamma, j)
    shock = sedov_shock(t, gamma, j, e0, rho0)
    inside = r < shock.radius
    lam = np.where(inside, r / shock.radius, 1.0)
    _, _, f, g, h = fn.of_s(fn.s_of_lambda(lam))
    rho = np.where(inside, shock.rho * g, rho0)
    u = np.where(inside, shock.u * f, 0.0)
    p = np.where(inside, shock.p * h, p0)
    return rho, u, p
