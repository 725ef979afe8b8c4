"""The two-degree-of-freedom bicycle (single-track) model of the course's equation 1.

States x = [v_y, r] (lateral velocity of the centre of gravity in body axes, yaw rate), input the
steering-wheel angle delta_H (road-wheel angle delta = delta_H / i_s), outputs the yaw rate and
the lateral acceleration a_y = dv_y/dt + v r. Linear tyres: F_y,front = C12 alpha_f,
F_y,rear = C34 alpha_r with alpha_f = delta - (v_y + f r)/v, alpha_r = -(v_y - b r)/v
(C12, C34 > 0: each is the sum of an axle's two tyres).

From m (dv_y/dt + v r) = F_yf + F_yr and J_z dr/dt = f F_yf - b F_yr:

    A = [[-(C12 + C34)/(m v),   -v + (b C34 - f C12)/(m v)],
         [ (b C34 - f C12)/(J_z v), -(f^2 C12 + b^2 C34)/(J_z v)]],   B = [C12/m, f C12/J_z]^T / i_s

The paper prints the (2,1) element as -(f C12 + b C34)/(J_z v); differentiating the yaw moment
f F_yf - b F_yr with respect to v_y gives (-f C12 + b C34)/v, so the element is
(b C34 - f C12)/(J_z v) (the same combination as the (1,2) element). That is what is built here.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

STATES = ["lateral_velocity", "yaw_rate_state"]
INPUT = "steering_wheel_angle"
OUTPUTS = ["yaw_rate", "lateral_acceleration"]


@dataclass(frozen=True)
class Bicycle:
    mass: float  # m [kg]
    yaw_inertia: float  # J_z [kg m^2]
    front_distance: float  # f, CG to front axle [m]
    rear_distance: float  # b, CG to rear axle [m]
    front_stiffness: float  # C12 [N/rad], axle
    rear_stiffness: float  # C34 [N/rad], axle
    steering_ratio: float  # i_s [-]

    def __post_init__(self) -> None:
        for name in ("mass", "yaw_inertia", "front_stiffness", "rear_stiffness", "steering_ratio"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive")
        if not (self.front_distance > 0 and self.rear_distance > 0):
            raise ValueError("front_distance and rear_distance must be positive")

    @property
    def wheelbase(self) -> float:
        return self.front_distance + self.rear_distance

    def matrices(self, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) at forward speed ``speed`` [m/s] (outputs: yaw rate, lateral acceleration)."""
        if not speed > 0:
            raise ValueError("speed must be positive")
        m, J, f, b = self.mass, self.yaw_inertia, self.front_distance, self.rear_distance
        C12, C34, i_s, v = self.front_stiffness, self.rear_stiffness, self.steering_ratio, speed
        A = np.array([
            [-(C12 + C34) / (m * v), -v + (b * C34 - f * C12) / (m * v)],
            [(b * C34 - f * C12) / (J * v), -(f**2 * C12 + b**2 * C34) / (J * v)],
        ])
        B = np.array([[C12 / m], [f * C12 / J]]) / i_s
        # a_y = dv_y/dt + v r = A[0] x + B[0] u + v r
        C = np.array([[0.0, 1.0], A[0] + np.array([0.0, v])])
        D = np.array([[0.0], [B[0, 0]]])
        return A, B, C, D

    def state_space(self, speed: float) -> control.StateSpace:
        A, B, C, D = self.matrices(speed)
        return control.ss(A, B, C, D, states=STATES, inputs=[INPUT], outputs=OUTPUTS)

    # -- closed forms (section 3 of the reference) --------------------------------------------

    def stability_factor(self) -> float:
        """K = m (b C34 - f C12) / (C12 C34 L^2) [s^2/m^2] (> 0 understeer)."""
        m, f, b, C12, C34, L = (self.mass, self.front_distance, self.rear_distance, self.front_stiffness,
                                self.rear_stiffness, self.wheelbase)
        return m * (b * C34 - f * C12) / (C12 * C34 * L**2)

    def yaw_rate_gain(self, speed: float) -> float:
        """Steady-state r / delta_H = v / (L (1 + K v^2)) / i_s [1/s]."""
        return speed / (self.wheelbase * (1 + self.stability_factor() * speed**2)) / self.steering_ratio

    def lateral_acceleration_gain(self, speed: float) -> float:
        return speed * self.yaw_rate_gain(speed)

    def characteristic_speed(self) -> float | None:
        K = self.stability_factor()
        return float(1 / np.sqrt(K)) if K > 0 else None

    def yaw_transfer_coefficients(self, speed: float) -> tuple[float, float, float, float]:
        """(b1, b0, a1, a0) of r/delta_H = (b1 s + b0)/(s^2 + a1 s + a0)."""
        m, J, f, b = self.mass, self.yaw_inertia, self.front_distance, self.rear_distance
        C12, C34, i_s, v, L = self.front_stiffness, self.rear_stiffness, self.steering_ratio, speed, self.wheelbase
        a1 = (C12 + C34) / (m * v) + (f**2 * C12 + b**2 * C34) / (J * v)
        a0 = C12 * C34 * L**2 / (m * J * v**2) + (b * C34 - f * C12) / J
        b1 = f * C12 / (J * i_s)
        b0 = C12 * C34 * L / (m * J * v * i_s)
        return b1, b0, a1, a0
