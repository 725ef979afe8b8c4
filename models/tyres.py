"""Tyre force models: a combined-slip Magic-Formula-shaped tyre (physics only, no pydantic).

Sign conventions (written once, used by every vehicle model here)
-----------------------------------------------------------------
Wheel axes: x forward along the wheel heading, y to the left, z up.
Contact-patch velocity (u, w): the wheel centre's velocity in wheel axes.
Rolling speed: omega * r (omega >= 0 rolling forward).
Slip velocity: V_s = (u - omega r, w) -- how fast the tread slides over the road.
Practical slip (a vector): s = V_s / |V| with |V| = |(u, w)| (never below ``v_min``), so
  pure braking: s_x = (u - omega r)/u in [0, 1] (1 = locked), pure cornering: s_y = sin(alpha).

Force law
---------
Normalised slip  q = sqrt((s_x/s_px)^2 + (s_y/s_py)^2), q = 1 at the peak of both pure-slip curves.
Magnitude        |F| = mu_p N sin(C atan(B q))   (Magic Formula with D = mu_p N, E = 0)
  C = 2 - (2/pi) asin(mu_s/mu_p)  so that |F| -> mu_s N as q -> infinity (sliding),
  B = tan(pi/(2C))                so that the peak (|F| = mu_p N) is at q = 1.
  So |F| <= mu_p N for every slip: the friction circle is built in.
Direction        F = -|F| d,   d = unit((1-lam) d_adh + lam d_slide)
  d_adh  = (s_x/s_px, s_y/s_py)/q   (gives the linear law F_x = -C_x s_x, F_y = -C_y s_y at small slip)
  d_slide = V_s/|V_s|               (sliding friction opposes the sliding velocity)
  lam = clip((q - 1)/(q_lock - 1), 0, 1), q_lock = 1/max(s_px, s_py) = the smallest q a locked
  wheel can have, so a locked wheel (omega = 0) always gives F = -mu_s N V/|V| exactly (mu_s in the
  limit of large q; at lock |F| = mu_p N sin(C atan(B q_lock)), between mu_s N and mu_p N -- see
  :meth:`CombinedSlipTyre.locked_force_ratio`).
The blend of directions is the hand-written part: the brush model (Gaefvert & Svendenius 2003)
gives the same two limits; we keep the Magic-Formula shape because its peak and sliding values are
direct parameters students recognise. Stiffnesses: C_x = mu_p B C / s_px and
C_y = mu_p B C / s_py, per newton of load (1/unit slip, 1/rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class CombinedSlipTyre:
    """An axle's tyres: peak and sliding friction, longitudinal peak slip, cornering stiffness.

    ``cornering_coefficient`` is the cornering stiffness per newton of load (N/rad per N), so the
    axle's cornering stiffness is ``cornering_coefficient * N``.
    """

    mu_peak: float = 0.8
    mu_slide: float = 0.65
    slip_peak: float = 0.12
    cornering_coefficient: float = 6.0
    v_min: float = 0.5  # m/s: slip is computed against at least this speed (no 1/0 at standstill)
    B: float = field(init=False)
    C: float = field(init=False)
    slip_peak_lateral: float = field(init=False)

    def __post_init__(self) -> None:
        if not (self.mu_peak > 0):
            raise ValueError(f"mu_peak must be > 0, got {self.mu_peak}")
        if not (0 < self.mu_slide < self.mu_peak):
            raise ValueError(f"mu_slide must be in (0, mu_peak={self.mu_peak}), got {self.mu_slide}")
        if self.mu_slide / self.mu_peak > 0.99:
            raise ValueError("mu_slide/mu_peak must be <= 0.99 (the curve needs a peak)")
        if not (0 < self.slip_peak < 0.6):
            raise ValueError(f"slip_peak must be in (0, 0.6), got {self.slip_peak}")
        if not (self.cornering_coefficient > 0):
            raise ValueError(f"cornering_coefficient must be > 0, got {self.cornering_coefficient}")
        C = 2.0 - 2.0 / math.pi * math.asin(self.mu_slide / self.mu_peak)
        B = math.tan(math.pi / (2.0 * C))
        s_py = self.mu_peak * B * C / self.cornering_coefficient
        if not (s_py < 0.9):
            raise ValueError(
                f"cornering_coefficient {self.cornering_coefficient} is too small for mu_peak {self.mu_peak}: "
                f"the lateral peak would be at sin(alpha) = {s_py:.2f} (needs < 0.9)"
            )
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "slip_peak_lateral", s_py)

    # -- pure slip ------------------------------------------------------------------------------

    def force_ratio(self, q: float) -> float:
        """|F|/N at normalised slip q >= 0."""
        return self.mu_peak * math.sin(self.C * math.atan(self.B * q))

    def longitudinal_stiffness(self) -> float:
        """dF_x/ds_x at zero slip per newton of load (1/unit slip)."""
        return self.mu_peak * self.B * self.C / self.slip_peak

    def locked_force_ratio(self, slip_angle: float = 0.0) -> float:
        """|F|/N of a locked wheel sliding at ``slip_angle`` (rad) to its heading."""
        sx, sy = math.cos(slip_angle), math.sin(slip_angle)
        q = math.hypot(sx / self.slip_peak, sy / self.slip_peak_lateral)
        return self.force_ratio(q)

    # -- combined slip --------------------------------------------------------------------------

    def forces(self, N: float, u: float, w: float, omega_r: float) -> tuple[float, float]:
        """(F_x, F_y) in wheel axes for load N, contact velocity (u, w) and rolling speed omega*r."""
        if N <= 0.0:
            return 0.0, 0.0
        vsx = u - omega_r
        vsy = w
        vs = math.hypot(vsx, vsy)
        if vs == 0.0:
            return 0.0, 0.0
        v = math.hypot(u, w)
        if v < self.v_min:
            v = self.v_min
        sx = vsx / v
        sy = vsy / v
        ax = sx / self.slip_peak
        ay = sy / self.slip_peak_lateral
        q = math.hypot(ax, ay)
        mag = N * self.mu_peak * math.sin(self.C * math.atan(self.B * q))
        q_lock = 1.0 / max(self.slip_peak, self.slip_peak_lateral)
        lam = (q - 1.0) / (q_lock - 1.0)
        if lam <= 0.0:
            dx, dy = ax / q, ay / q
        elif lam >= 1.0:
            dx, dy = vsx / vs, vsy / vs
        else:
            dx = (1.0 - lam) * ax / q + lam * vsx / vs
            dy = (1.0 - lam) * ay / q + lam * vsy / vs
            n = math.hypot(dx, dy)
            dx, dy = dx / n, dy / n
        return -mag * dx, -mag * dy
