"""Drivers: a speed controller that follows a cycle and a preview steering driver that follows a
route. Plain functions on numpy arrays (so a vehicle model evaluates them inside its right-hand
side, for one state or many at once).

Speed: the demanded wheel force is feed-forward (mass x reference acceleration + the road load at
the reference speed) plus feedback on the speed error and on the distance error (the car's route
station against the cycle's distance). The distance term is what keeps the car at its place on the
route, so it reaches the split-friction patch when the cycle does, in every coupling mode. When a
wheel spins (slip above 0.15) the drive force is eased off, as a driver or a traction control does.

Steering (reference vehicle-models.md section 4.2, preview follower): feed-forward from the route's
curvature ahead (Ackermann angle plus the understeer term eta a_y) plus a correction from the
lateral error of a preview point a distance L_p = max(L_min, v T_p) ahead of the car:
    delta = atan(L kappa) + eta v^2 kappa - 2 L e_p / L_p^2
(2 e / L_p^2 is the curvature that brings the car back onto the route at the preview point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SpeedController:
    speed_gain: float = 1.5  # 1/s: acceleration per m/s of speed error
    distance_gain: float = 0.6  # 1/s^2: acceleration per m of distance error
    max_deceleration: float = 9.0  # m/s^2 the driver may ask for
    hold_force: float = 3000.0  # N of brake force while the cycle stands still
    distance_limit: float = 0.5  # m
    slip_threshold: float = 0.15  # longitudinal slip above which the driver eases off the throttle
    slip_band: float = 0.05

    def wheel_force(self, mass, v_ref, a_ref, s_ref, v, s, road_load_ref):
        """Demanded total wheel force [N] (> 0 drive, < 0 brake)."""
        accel = a_ref + self.speed_gain * (v_ref - v) + self.distance_gain * self.distance_error(s_ref - s)
        accel = np.maximum(accel, -self.max_deceleration)
        return mass * accel + road_load_ref

    def distance_error(self, error):
        """The distance error the driver acts on: itself when small, at most +-distance_limit
        (smoothly, tanh): a car that lost distance (spinning on ice) makes it up gently instead of
        racing and braking behind the cycle."""
        return self.distance_limit * np.tanh(np.asarray(error) / self.distance_limit)

    def traction_factor(self, max_slip):
        """Share of the demanded drive force the driver (or a traction control) lets through when a
        wheel spins: 1 up to ``slip_threshold``, falling smoothly (1/(1 + x^2)) above it. Without it
        a front wheel on ice would spin at many times the road speed under the distance feedback."""
        excess = np.maximum(np.asarray(max_slip) - self.slip_threshold, 0.0) / self.slip_band
        return 1.0 / (1.0 + excess * excess)

    def hold_weight(self, v_ref):
        """1 while the cycle stands still (brake held), 0 once it moves faster than 0.2 m/s."""
        return np.clip(1.0 - np.asarray(v_ref) / 0.2, 0.0, 1.0)


@dataclass(frozen=True)
class PreviewSteering:
    preview_time: float = 0.8  # s
    min_preview: float = 5.0  # m
    understeer_gradient: float = 0.0  # rad per m/s^2 (eta), from the car's axle stiffnesses

    def preview_distance(self, v):
        return np.maximum(self.min_preview, self.preview_time * np.abs(v))

    def road_wheel_angle(self, wheelbase, v, curvature_ahead, preview_error, preview_distance):
        """Road-wheel angle [rad] (positive left) from the curvature ahead and the preview error
        (positive when the preview point is left of the route)."""
        ff = np.arctan(wheelbase * curvature_ahead) + self.understeer_gradient * v * v * curvature_ahead
        return ff - 2.0 * wheelbase * preview_error / preview_distance**2
