"""Drivers: a speed controller that follows a cycle and a preview steering driver that follows a
route. Plain functions on numpy arrays (so a vehicle model evaluates them inside its right-hand
side, for one state or many at once).

Speed: the driver aims at the reference averaged over a one-second window (:meth:`SpeedController.aim`);
the demanded wheel force is feed-forward (mass x that speed's slope + the road load at it) plus feedback on the speed error and on the distance error (the car's route
station against the cycle's distance). The distance term is what keeps the car at its place on the
route, so it reaches the split-friction patch when the cycle does, in every coupling mode. When a
wheel spins (slip above 0.15) the drive force is eased off, as a driver or a traction control does.

Steering (reference vehicle-models.md section 4.2, preview follower): feed-forward from the route's
curvature at the centre of gravity (Ackermann angle plus the understeer term eta a_y; taken at the
front axle it turned in early and cut the 6 m junction turns by 0.5 m) plus a correction from the
lateral error e_p of a preview point L_p = max(L_min, v T_p) ahead of the car:
    delta = atan(L kappa) + eta v^2 kappa - 2 L e_p / L_p^2
(2 e / L_p^2 is the curvature that brings the car back onto the route at the preview point). The
preview point is where the car gets to if it follows the route's own shape: the route's chord from
the car's station to s + L_p, laid off from the car (not a point straight ahead). A
point straight ahead lies L_p^2 kappa / 2 outside a curve even for a car on the line, so the
correction would double the feed-forward and the car would cut every corner by ~L_p^2 kappa / 2
(a pure-pursuit driver: 1.2 m in an 18 m corner at 30 km/h).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.jit import njit_cached


@dataclass(frozen=True)
class SpeedController:
    speed_gain: float = 1.5  # 1/s: acceleration per m/s of speed error
    distance_gain: float = 0.6  # 1/s^2: acceleration per m of distance error
    max_deceleration: float = 9.0  # m/s^2 the driver may ask for
    hold_force: float = 3000.0  # N of brake force while the cycle stands still
    distance_limit: float = 2.0  # m
    slip_threshold: float = 0.15  # longitudinal slip above which the driver eases off the throttle
    slip_band: float = 0.05
    # m/s of wheel slip the driver lets a wheel spin before easing off at low speed (where a slip
    # ratio of 0.15 is a fraction of a wheel turn: a traction control's threshold is a slip speed of
    # a few km/h there); it also lets a spinning front wheel show the coupling a slip speed
    slip_speed_allowance: float = 1.0

    feed_forward_window: float = 1.0  # s: the reference is averaged over this window (centred) for the driver

    def aim(self, t, v, s):
        """The speed the driver aims at and the acceleration it feeds forward, on the reference grid
        (t, v, s = integral of v): the reference averaged over the window W around each time,
        (s(t + W/2) - s(t - W/2)) / W, and that average's slope, (v(t + W/2) - v(t - W/2)) / W.
        The cycle's own slope steps at every breakpoint (each second of the UDDS): a step in the
        feed-forward, or a kink in the speed aimed at, is a corner of the right-hand side that a
        stiff solver must creep over (and no driver follows a kink exactly). Held at the ends."""
        t, v, s = np.asarray(t, float), np.asarray(v, float), np.asarray(s, float)
        half, w = 0.5 * self.feed_forward_window, self.feed_forward_window
        ahead, behind = t + half, t - half
        distance = np.interp(ahead, t, s) + v[-1] * np.maximum(ahead - t[-1], 0.0) - (
            np.interp(behind, t, s) + v[0] * np.minimum(behind - t[0], 0.0))
        return distance / w, (np.interp(ahead, t, v) - np.interp(behind, t, v)) / w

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

    def traction_factor(self, max_slip, v):
        """Share of the demanded drive force the driver (or a traction control) lets through when a
        wheel spins: :func:`traction_law`. Without it a front wheel on ice would spin at many times
        the road speed under the distance feedback."""
        return traction_law(max_slip, v, self.slip_threshold, self.slip_speed_allowance, self.slip_band)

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

    def road_wheel_angle(self, wheelbase, cg_to_rear, v, vy, x, y, heading, route_here, route_curvature,
                         preview_distance, preview_route, curvature_ahead):
        """Road-wheel angle [rad] (positive left): :func:`steering_law` with this driver's gain;
        route_here and preview_route are (x, y, heading) of the route at the car and at the preview."""
        return steering_law(wheelbase, cg_to_rear, self.understeer_gradient, v, vy, x, y, heading, route_here[0],
                            route_here[1], route_here[2], route_curvature, preview_distance, preview_route[0],
                            preview_route[1], preview_route[2], curvature_ahead)


@njit_cached
def steering_law(wheelbase, cg_to_rear, understeer_gradient, v, vy, x, y, heading, x_r, y_r, heading_r,
                 route_curvature, preview_distance, x_p, y_p, heading_p, curvature_ahead):
    """The preview steering law (module text), written once: the vehicle model calls it on arrays and
    its compiled right-hand side on floats. (x, y, heading, v, vy) the car; (x_r, y_r, heading_r) and
    route_curvature the route at the car's station, (x_p, y_p, heading_p) at the preview station,
    curvature_ahead at the front axle. The predicted point is the route's own chord from the car's
    station to the preview station (length and angle to the route's heading, exact on clothoids as
    on arcs), laid off from the car in the direction its centre of gravity moves, heading + body
    slip: measured (atan(vy/v)) when moving, the kinematic atan(b kappa) of a slow turn below
    1-2 m/s (where vy/v says nothing; in a 6 m junction turn the two directions differ by 0.25 rad,
    1.2 m at the preview point)."""
    moving = np.minimum(np.maximum(np.abs(v) - 0.3, 0.0) / 0.5, 1.0)
    slip = moving * np.arctan2(vy, np.maximum(np.abs(v), 0.1)) + (1.0 - moving) * np.arctan(cg_to_rear * route_curvature)
    dx, dy = x_p - x_r, y_p - y_r
    chord = np.sqrt(dx * dx + dy * dy)
    turn = np.arctan2(dy, dx) - heading_r
    turn = np.arctan2(np.sin(turn), np.cos(turn))
    direction = heading + slip + turn
    preview_error = (-(x + chord * np.cos(direction) - x_p) * np.sin(heading_p)
                     + (y + chord * np.sin(direction) - y_p) * np.cos(heading_p))
    ff = np.arctan(wheelbase * curvature_ahead) + understeer_gradient * v * v * curvature_ahead
    return ff - 2.0 * wheelbase * preview_error / (preview_distance * preview_distance)


@njit_cached
def traction_law(max_slip, v, threshold, allowance, band):
    """1 up to the slip threshold, falling smoothly (1/(1 + x^2)) above it; the threshold is the slip
    ratio ``threshold`` plus ``allowance`` m/s of slip speed at the car's speed v (below 1 m/s taken
    at 1 m/s). Written once: the model calls it on arrays, the compiled right-hand side on floats."""
    limit = threshold + allowance / np.maximum(np.abs(v), 1.0)
    excess = np.maximum(max_slip - limit, 0.0) / band
    return 1.0 / (1.0 + excess * excess)
