"""The project's Magic Formula tyre (MF 6.1 form, Pacejka 2006 / 2012): pure and combined slip,
load dependence, camber, friction scaling and relaxation lengths. Physics only (numpy).

Every formula is the one restated in ``shared/reference/vehicle-models.md`` section 2.2 (itself the
published MF 6.1 formulation), with all scaling factors lambda = 1 except the friction scale
``mu_scale`` (lambda_mu, applied to both mu_x and mu_y and to the vertical shifts that scale with
friction). The coefficient set is Pacejka, *Tyre and Vehicle Dynamics* 2nd ed. (2006), Table A3.1,
205/60R15 91V at 2.2 bar (:meth:`MagicFormulaTyre.pacejka_205_60r15`). The self-aligning moment is
not modelled (none of the labs that use this module needs it yet).

Sign conventions (ISO 8855 tyre axes, as the coefficient set)
--------------------------------------------------------------
Axes: x forward along the wheel heading, y to the left, z up. ``Fz`` is the (positive) load.
Contact-point velocity: (Vx, Vcy) in wheel axes; rolling speed omega * Re (omega > 0 forward).
Longitudinal slip: kappa = -Vsx / |Vx| with Vsx = Vx - omega Re, so kappa > 0 when driving
  (wheel faster than the road) and kappa = -1 at a locked wheel; Fx has the sign of kappa.
Slip angle: alpha = atan(Vcy / |Vx|): alpha > 0 when the contact point moves to the left. The
  published set has PDY1 < 0 and PKY1 < 0, so Fy(alpha > 0) < 0: the force opposes the sideslip
  (used as published, no abs()).
Camber gamma [rad]: positive when the wheel top leans to the +y side (ISO); only its square and
  the camber-thrust terms enter, so the sign matters for the camber thrust only.

Relaxation (first-order contact-patch lag, section 2.3 of the reference): the transient slips obey
  sigma_kappa d(kappa')/dt + |Vx| kappa' = -Vsx,   sigma_alpha d(alpha')/dt + |Vx| alpha' = Vcy
and kappa', alpha' are fed to :meth:`forces` instead of kappa, alpha. That form has no 1/|Vx|, so
it stays defined through standstill. sigma = |K / C_F| with the carcass stiffnesses C_Fx, C_Fy
(MF 6.1); the book gives none, so the defaults (400 kN/m, 100 kN/m) are the placeholders the
reference names -- assumptions, not measured data.

Not tabulated in Table A3.1 and set to 0 here (documented choice, as the `outlap` transcription):
REX1, REX2, REY1, REY2, RHY2, PEY5, PKY5, RBX3.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from models.jit import njit_cached


def _mf(B, C, E, x):
    """The Magic Formula shape sin(C atan(B x - E (B x - atan(B x))))."""
    bx = B * x
    return np.sin(C * np.arctan(bx - E * (bx - np.arctan(bx))))


def _mf_cos(B, C, E, x):
    """The weighting-function shape cos(C atan(B x - E (B x - atan(B x)))) of combined slip."""
    bx = B * x
    return np.cos(C * np.arctan(bx - E * (bx - np.arctan(bx))))


@dataclass(frozen=True)
class MagicFormulaTyre:
    """One tyre's MF 6.1 coefficients (names as in .tir files, lower case) and nominal data."""

    # nominal data
    Fz0: float = 4000.0  # N, FNOMIN
    R0: float = 0.313  # m, UNLOADED_RADIUS
    mass: float = 9.3  # kg
    # longitudinal, pure slip
    pcx1: float = 1.685
    pdx1: float = 1.210
    pdx2: float = -0.037
    pex1: float = 0.344
    pex2: float = 0.095
    pex3: float = -0.020
    pex4: float = 0.0
    pkx1: float = 21.51
    pkx2: float = -0.163
    pkx3: float = 0.245
    phx1: float = -0.002
    phx2: float = 0.002
    pvx1: float = 0.0
    pvx2: float = 0.0
    # longitudinal, combined slip
    rbx1: float = 12.35
    rbx2: float = -10.77
    rcx1: float = 1.092
    rex1: float = 0.0
    rex2: float = 0.0
    rhx1: float = 0.007
    # lateral, pure slip
    pcy1: float = 1.193
    pdy1: float = -0.990
    pdy2: float = 0.145
    pdy3: float = -11.23
    pey1: float = -1.003
    pey2: float = -0.537
    pey3: float = -0.083
    pey4: float = -4.787
    pky1: float = -14.95
    pky2: float = 2.130
    pky3: float = -0.028
    pky4: float = 2.0
    pky6: float = -0.92
    pky7: float = -0.24
    phy1: float = 0.003
    phy2: float = -0.001
    pvy1: float = 0.045
    pvy2: float = -0.024
    pvy3: float = -0.532
    pvy4: float = 0.039
    # lateral, combined slip
    rby1: float = 6.461
    rby2: float = 4.196
    rby3: float = -0.015
    rcy1: float = 1.081
    rey1: float = 0.0
    rhy1: float = 0.009
    rvy1: float = 0.053
    rvy2: float = -0.073
    rvy3: float = 0.517
    rvy4: float = 35.44
    rvy5: float = 1.9
    rvy6: float = -10.71
    # rolling resistance moment coefficient (My = -qsy1 R0 Fz)
    qsy1: float = 0.01
    # carcass stiffnesses for the relaxation lengths (placeholders, see module docstring)
    cfx: float = 400e3  # N/m
    cfy: float = 100e3  # N/m
    mu_scale: float = 1.0  # lambda_mu of this instance; a call's mu_scale multiplies it
    gamma_max: float = 0.15  # rad: the (1 + PDY3 gamma^2) denominator of the book diverges near 0.3
    name: str = field(default="MF 6.1")

    @classmethod
    def pacejka_205_60r15(cls, **changes) -> "MagicFormulaTyre":
        """Pacejka 2006 Table A3.1: 205/60R15 91V, 2.2 bar (the defaults of this class)."""
        return replace(cls(name="Pacejka 2006 Table A3.1, 205/60R15 91V, 2.2 bar"), **changes)

    # -- helpers --------------------------------------------------------------------------------

    def _dfz(self, Fz):
        return (np.asarray(Fz, dtype=float) - self.Fz0) / self.Fz0

    def _gamma(self, gamma):
        g = np.asarray(gamma, dtype=float)
        return np.clip(g, -self.gamma_max, self.gamma_max)

    # -- longitudinal, pure slip --------------------------------------------------------------

    def _fx0_terms(self, kappa, Fz, mu):
        dfz = self._dfz(Fz)
        Fz = np.asarray(Fz, dtype=float)
        Cx = self.pcx1
        mux = (self.pdx1 + self.pdx2 * dfz) * mu
        Dx = mux * Fz
        Kx = Fz * (self.pkx1 + self.pkx2 * dfz) * np.exp(self.pkx3 * dfz)
        SHx = self.phx1 + self.phx2 * dfz
        SVx = Fz * (self.pvx1 + self.pvx2 * dfz) * mu
        kx = np.asarray(kappa, dtype=float) + SHx
        Ex = np.minimum((self.pex1 + self.pex2 * dfz + self.pex3 * dfz**2) * (1.0 - self.pex4 * np.sign(kx)), 1.0)
        Bx = Kx / (Cx * Dx + 1e-12)
        return Bx, Cx, Dx, Ex, kx, SVx, Kx

    def fx_pure(self, kappa, Fz, gamma=0.0, mu_scale=1.0):
        """Pure longitudinal force Fx0 [N] (camber does not enter Fx0 in MF 6.1 with these terms)."""
        Bx, Cx, Dx, Ex, kx, SVx, _ = self._fx0_terms(kappa, Fz, self.mu_scale * np.asarray(mu_scale, dtype=float))
        return Dx * _mf(Bx, Cx, Ex, kx) + SVx

    # -- lateral, pure slip -------------------------------------------------------------------

    def _fy0_terms(self, alpha, Fz, gamma, mu):
        dfz = self._dfz(Fz)
        Fz = np.asarray(Fz, dtype=float)
        g = self._gamma(gamma)
        Cy = self.pcy1
        muy = (self.pdy1 + self.pdy2 * dfz) / (1.0 + self.pdy3 * g**2) * mu
        Dy = muy * Fz
        Ky = self.pky1 * self.Fz0 * np.sin(self.pky4 * np.arctan(Fz / (self.pky2 * self.Fz0))) / (1.0 + self.pky3 * g**2)
        Kyg0 = Fz * (self.pky6 + self.pky7 * dfz)
        SVyg = Fz * (self.pvy3 + self.pvy4 * dfz) * g * mu
        SHy = self.phy1 + self.phy2 * dfz + (Kyg0 * g - SVyg) / (Ky - 1e-9)
        SVy = Fz * (self.pvy1 + self.pvy2 * dfz) * mu + SVyg
        ay = np.asarray(alpha, dtype=float) + SHy
        Ey = np.minimum((self.pey1 + self.pey2 * dfz) * (1.0 - (self.pey3 + self.pey4 * g) * np.sign(ay)), 1.0)
        # Dy < 0 and Ky < 0 for this ISO set: By = Ky/(Cy Dy) > 0 (guard the zero-load case)
        By = Ky / (Cy * Dy - 1e-12)
        return By, Cy, Dy, Ey, ay, SVy, Ky, muy

    def fy_pure(self, alpha, Fz, gamma=0.0, mu_scale=1.0):
        """Pure lateral force Fy0 [N] (ISO: negative for positive slip angle)."""
        By, Cy, Dy, Ey, ay, SVy, _, _ = self._fy0_terms(alpha, Fz, gamma, self.mu_scale * np.asarray(mu_scale, dtype=float))
        return Dy * _mf(By, Cy, Ey, ay) + SVy

    # -- combined slip ------------------------------------------------------------------------

    def forces(self, kappa, alpha, Fz, gamma=0.0, mu_scale=1.0):
        """Combined-slip (Fx, Fy) [N] for slip ratio ``kappa``, slip angle ``alpha`` [rad], load
        ``Fz`` [N] (zero or negative load gives zero force), camber ``gamma`` [rad] and friction
        scale ``mu_scale`` (multiplies the instance's). Broadcasts over numpy arrays."""
        mu = self.mu_scale * np.asarray(mu_scale, dtype=float)
        Fz_in = np.asarray(Fz, dtype=float)
        Fz = np.maximum(Fz_in, 1e-3)
        kappa = np.asarray(kappa, dtype=float)
        alpha = np.asarray(alpha, dtype=float)
        g = self._gamma(gamma)
        dfz = self._dfz(Fz)
        Bx, Cx, Dx, Ex, kx, SVx, _ = self._fx0_terms(kappa, Fz, mu)
        Fx0 = Dx * _mf(Bx, Cx, Ex, kx) + SVx
        By, Cy, Dy, Ey, ay, SVy, _, muy = self._fy0_terms(alpha, Fz, g, mu)
        Fy0 = Dy * _mf(By, Cy, Ey, ay) + SVy
        # weighting of Fx by alpha
        Bxa = self.rbx1 * np.cos(np.arctan(self.rbx2 * kappa))
        Exa = np.minimum(self.rex1 + self.rex2 * dfz, 1.0)
        SHxa = self.rhx1
        Gxa = _mf_cos(Bxa, self.rcx1, Exa, alpha + SHxa) / _mf_cos(Bxa, self.rcx1, Exa, SHxa)
        # weighting of Fy by kappa, plus the kappa-induced 'ply-steer' force SVyk
        Byk = self.rby1 * np.cos(np.arctan(self.rby2 * (alpha - self.rby3)))
        Eyk = np.minimum(self.rey1, 1.0)
        SHyk = self.rhy1
        Gyk = _mf_cos(Byk, self.rcy1, Eyk, kappa + SHyk) / _mf_cos(Byk, self.rcy1, Eyk, SHyk)
        DVyk = muy * Fz * (self.rvy1 + self.rvy2 * dfz + self.rvy3 * g) * np.cos(np.arctan(self.rvy4 * alpha))
        SVyk = DVyk * np.sin(self.rvy5 * np.arctan(self.rvy6 * kappa))
        loaded = Fz_in > 0
        Fx = np.where(loaded, Fx0 * Gxa, 0.0)
        Fy = np.where(loaded, Fy0 * Gyk + SVyk, 0.0)
        return Fx, Fy

    # -- stiffnesses, relaxation, rolling resistance ------------------------------------------

    def slip_stiffness(self, Fz, mu_scale=1.0):
        """dFx0/dkappa at kappa = 0 [N per unit slip] (exact slope of the formula at the origin;
        the coefficient Kx = BCD is the slope at kappa = -SHx, within 0.1 % of it)."""
        Bx, Cx, Dx, Ex, kx, _, _ = self._fx0_terms(0.0, Fz, self.mu_scale * mu_scale)
        return _mf_slope(Bx, Cx, Dx, Ex, kx)

    def cornering_stiffness(self, Fz, gamma=0.0, mu_scale=1.0):
        """dFy0/dalpha at alpha = 0 [N/rad] (negative for this ISO set)."""
        By, Cy, Dy, Ey, ay, _, _, _ = self._fy0_terms(0.0, Fz, gamma, self.mu_scale * mu_scale)
        return _mf_slope(By, Cy, Dy, Ey, ay)

    def relaxation_lengths(self, Fz):
        """(sigma_kappa, sigma_alpha) [m] = (|Kx/C_Fx|, |Ky/C_Fy|) at this load, camber 0 (MF 6.1)."""
        _, _, _, _, _, _, Kx = self._fx0_terms(0.0, Fz, self.mu_scale)
        _, _, _, _, _, _, Ky, _ = self._fy0_terms(0.0, Fz, 0.0, self.mu_scale)
        return np.abs(Kx / self.cfx), np.abs(Ky / self.cfy)

    def rolling_resistance_coefficient(self) -> float:
        """f_r such that the rolling-resistance force is f_r Fz (My = -QSY1 R0 Fz, so f_r = QSY1)."""
        return self.qsy1


def _mf_slope(B, C, D, E, x):
    """d/dx of D sin(C atan(phi)), phi = B x - E (B x - atan(B x)), evaluated at x."""
    bx = B * x
    phi = bx - E * (bx - np.arctan(bx))
    dphi = B - E * (B - B / (1.0 + bx**2))
    return D * np.cos(C * np.arctan(phi)) * C / (1.0 + phi**2) * dphi


# -- one tyre on plain floats, compiled ------------------------------------------------------------

# The coefficients :func:`forces_packed` reads, in the order of :attr:`MagicFormulaTyre.packed`.
PACKED_FIELDS = ("Fz0", "mu_scale", "gamma_max", "pcx1", "pdx1", "pdx2", "pex1", "pex2", "pex3", "pex4", "pkx1",
                 "pkx2", "pkx3", "phx1", "phx2", "pvx1", "pvx2", "rbx1", "rbx2", "rcx1", "rex1", "rex2", "rhx1",
                 "pcy1", "pdy1", "pdy2", "pdy3", "pey1", "pey2", "pey3", "pey4", "pky1", "pky2", "pky3", "pky4",
                 "pky6", "pky7", "phy1", "phy2", "pvy1", "pvy2", "pvy3", "pvy4", "rby1", "rby2", "rby3", "rcy1",
                 "rey1", "rhy1", "rvy1", "rvy2", "rvy3", "rvy4", "rvy5", "rvy6")


def _packed(self: MagicFormulaTyre) -> np.ndarray:
    """The coefficients as one float array (:data:`PACKED_FIELDS`), for compiled code (computed once
    per instance: the dataclass is frozen)."""
    return np.array([float(getattr(self, f)) for f in PACKED_FIELDS])


MagicFormulaTyre.packed = functools.cached_property(_packed)
MagicFormulaTyre.packed.__set_name__(MagicFormulaTyre, "packed")


@njit_cached
def forces_packed(c, kappa, alpha, Fz, gamma, mu_scale):
    """:meth:`MagicFormulaTyre.forces` for one tyre on floats, coefficients ``c`` =
    ``tyre.packed``; compiled (numba) so a vehicle right-hand side can call it from compiled code.

    Hand-written twin of the vectorised method because numpy's per-call overhead (about 1 us per
    operation on tiny arrays) would dominate a right-hand side evaluated ~10^5 times per run;
    tests check that both give the same forces."""
    if Fz <= 0:
        return 0.0, 0.0
    (Fz0, mu0, gamma_max, pcx1, pdx1, pdx2, pex1, pex2, pex3, pex4, pkx1, pkx2, pkx3, phx1, phx2, pvx1, pvx2,
     rbx1, rbx2, rcx1, rex1, rex2, rhx1) = (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11],
                                          c[12], c[13], c[14], c[15], c[16], c[17], c[18], c[19], c[20], c[21], c[22])
    (pcy1, pdy1, pdy2, pdy3, pey1, pey2, pey3, pey4, pky1, pky2, pky3, pky4, pky6, pky7, phy1, phy2, pvy1, pvy2,
     pvy3, pvy4) = (c[23], c[24], c[25], c[26], c[27], c[28], c[29], c[30], c[31], c[32], c[33], c[34], c[35], c[36],
                    c[37], c[38], c[39], c[40], c[41], c[42])
    (rby1, rby2, rby3, rcy1, rey1, rhy1, rvy1, rvy2, rvy3, rvy4, rvy5, rvy6) = (
        c[43], c[44], c[45], c[46], c[47], c[48], c[49], c[50], c[51], c[52], c[53], c[54])
    mu = mu0 * mu_scale
    g = min(max(gamma, -gamma_max), gamma_max)
    dfz = (Fz - Fz0) / Fz0
    atan, sin, cos = math.atan, math.sin, math.cos
    # Fx0
    Dx = (pdx1 + pdx2 * dfz) * mu * Fz
    Kx = Fz * (pkx1 + pkx2 * dfz) * math.exp(pkx3 * dfz)
    kx = kappa + phx1 + phx2 * dfz
    sgn = 1.0 if kx > 0 else (-1.0 if kx < 0 else 0.0)
    Ex = min((pex1 + pex2 * dfz + pex3 * dfz * dfz) * (1.0 - pex4 * sgn), 1.0)
    Bx = Kx / (pcx1 * Dx + 1e-12)
    bx = Bx * kx
    Fx0 = Dx * sin(pcx1 * atan(bx - Ex * (bx - atan(bx)))) + Fz * (pvx1 + pvx2 * dfz) * mu
    # Fy0
    muy = (pdy1 + pdy2 * dfz) / (1.0 + pdy3 * g * g) * mu
    Dy = muy * Fz
    Ky = pky1 * Fz0 * sin(pky4 * atan(Fz / (pky2 * Fz0))) / (1.0 + pky3 * g * g)
    SVyg = Fz * (pvy3 + pvy4 * dfz) * g * mu
    SHy = phy1 + phy2 * dfz + (Fz * (pky6 + pky7 * dfz) * g - SVyg) / (Ky - 1e-9)
    ay = alpha + SHy
    sgn = 1.0 if ay > 0 else (-1.0 if ay < 0 else 0.0)
    Ey = min((pey1 + pey2 * dfz) * (1.0 - (pey3 + pey4 * g) * sgn), 1.0)
    By = Ky / (pcy1 * Dy - 1e-12)
    by = By * ay
    Fy0 = Dy * sin(pcy1 * atan(by - Ey * (by - atan(by)))) + Fz * (pvy1 + pvy2 * dfz) * mu + SVyg
    # combined slip
    # cos(atan(z)) = 1/sqrt(1 + z^2), sin(atan(z)) = z/sqrt(1 + z^2): the same values, fewer transcendentals
    Bxa = rbx1 / math.sqrt(1.0 + (rbx2 * kappa) ** 2)
    Exa = min(rex1 + rex2 * dfz, 1.0)
    x1, x0 = Bxa * (alpha + rhx1), Bxa * rhx1
    Gxa = cos(rcx1 * atan(x1 - Exa * (x1 - atan(x1)))) / cos(rcx1 * atan(x0 - Exa * (x0 - atan(x0))))
    Byk = rby1 / math.sqrt(1.0 + (rby2 * (alpha - rby3)) ** 2)
    Eyk = min(rey1, 1.0)
    y1, y0 = Byk * (kappa + rhy1), Byk * rhy1
    Gyk = cos(rcy1 * atan(y1 - Eyk * (y1 - atan(y1)))) / cos(rcy1 * atan(y0 - Eyk * (y0 - atan(y0))))
    DVyk = muy * Fz * (rvy1 + rvy2 * dfz + rvy3 * g) / math.sqrt(1.0 + (rvy4 * alpha) ** 2)
    return Fx0 * Gxa, Fy0 * Gyk + DVyk * sin(rvy5 * atan(rvy6 * kappa))


def forces_scalar(tyre: MagicFormulaTyre, kappa: float, alpha: float, Fz: float, gamma: float = 0.0,
                  mu_scale: float = 1.0) -> tuple[float, float]:
    """:meth:`MagicFormulaTyre.forces` for one tyre on Python floats (the compiled
    :func:`forces_packed`)."""
    return forces_packed(tyre.packed, float(kappa), float(alpha), float(Fz), float(gamma), float(mu_scale))
