"""The linear driver-vehicle loop with one preview point (after VDL's ClosedLoopLateral).

Any linear vehicle with input ``steering_wheel_angle`` and outputs ``lateral_velocity`` (v_y, body
axes) and ``yaw_rate`` (r) is closed with

- kinematics about straight running (small heading): d psi/dt = r, d y/dt = v_y + v psi;
- the preview point, ``T_p`` seconds ahead: y_p = y + v T_p psi;
- the driver: the error e = y_ref - y_p at the preview point (``y_ref`` is the loop's input, the
  lateral position of the path there) asks for the road-wheel angle that puts the car on a circle
  through the preview point, delta = 2 L e / (v T_p)^2 (Ackermann geometry of that circle), turns it
  into a steering-wheel angle with the ratio the driver *assumes*, ``i_s,driver``, and applies it
  through a first-order lag T_L: T_L d delta_H/dt = i_s,driver 2 L e / (v T_p)^2 - delta_H.

The loop's input is y_ref, its output the car's lateral position y. The blocks are joined with
python-control's ``interconnect`` by signal name.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from models.linear import Eigen, eigen


@dataclass(frozen=True)
class PreviewDriver:
    preview_time: float  # T_p [s]
    steering_ratio: float  # the ratio the driver assumes [-]
    wheelbase: float  # the driver's idea of L [m]
    lag: float = 0.05  # T_L [s]; 0 means no lag state

    def gain(self, speed: float) -> float:
        """Steering-wheel angle per metre of preview error [rad/m]."""
        return self.steering_ratio * 2 * self.wheelbase / (speed * self.preview_time) ** 2


def closed_loop(vehicle: control.StateSpace, speed: float, driver: PreviewDriver) -> control.StateSpace:
    """The loop from y_ref (preview-point path position) to y (car's lateral position)."""
    if not (speed > 0 and driver.preview_time > 0 and driver.steering_ratio > 0):
        raise ValueError("speed, preview_time and steering_ratio must be positive")
    car = control.ss(vehicle.A, vehicle.B[:, [vehicle.input_labels.index("steering_wheel_angle")]],
                     vehicle.C[[vehicle.output_labels.index("lateral_velocity"),
                                vehicle.output_labels.index("yaw_rate")], :],
                     vehicle.D[np.ix_([vehicle.output_labels.index("lateral_velocity"),
                                       vehicle.output_labels.index("yaw_rate")],
                                      [vehicle.input_labels.index("steering_wheel_angle")])],
                     states=list(vehicle.state_labels), inputs=["steering_wheel_angle"],
                     outputs=["lateral_velocity", "yaw_rate"], name="vehicle")
    # kinematics: states [psi, y], inputs [v_y, r], outputs [y, psi]
    kin = control.ss([[0.0, 0.0], [speed, 0.0]], [[0.0, 1.0], [1.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]], np.zeros((2, 2)),
                     states=["heading", "lateral_position"], inputs=["lateral_velocity", "yaw_rate"],
                     outputs=["y", "heading"], name="kinematics")
    k = driver.gain(speed)
    Tp = driver.preview_time
    # driver inputs [y_ref, y, heading] -> e = y_ref - y - v Tp psi -> lag -> delta_H
    row = np.array([[1.0, -1.0, -speed * Tp]]) * k
    if driver.lag > 0:
        drv = control.ss([[-1 / driver.lag]], row / driver.lag, [[1.0]], [[0.0, 0.0, 0.0]],
                         states=["driver_steering"], inputs=["y_ref", "y", "heading"],
                         outputs=["steering_wheel_angle"], name="driver")
    else:
        drv = control.ss(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((1, 0)), row,
                         inputs=["y_ref", "y", "heading"], outputs=["steering_wheel_angle"], name="driver")
    loop = control.interconnect([car, kin, drv], inputs=["y_ref"], outputs=["y"], name="driver_loop")
    return control.ss(loop.A, loop.B, loop.C, loop.D, states=list(loop.state_labels), inputs=["y_ref"],
                      outputs=["y"])


@dataclass
class LoopPoles:
    eigen: Eigen
    stable: bool
    dominant_damping: float  # damping ratio of the dominant pole (see loop_poles)
    dominant_frequency: float  # its natural frequency [rad/s]
    dominant_pole: complex
    least_damping: float  # the smallest damping ratio of any pole (suspension modes included)


def modal_peaks(sys: control.StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and each mode's peak contribution |r_k| / |Re lambda_k| to the SISO response
    (r_k = C v_k w_k^H B / (w_k^H v_k), the residue of the pole): a mode the input does not excite
    or the output does not see (heave and pitch in a lateral loop) has a zero contribution."""
    import scipy.linalg

    lam, W, V = scipy.linalg.eig(sys.A, left=True, right=True)
    res = np.array([abs((sys.C @ V[:, k])[0] * (W[:, k].conj() @ sys.B)[0] / (W[:, k].conj() @ V[:, k]))
                    for k in range(lam.size)])
    return lam, res / np.maximum(np.abs(lam.real), 1e-12)


def loop_poles(loop: control.StateSpace) -> LoopPoles:
    """Closed-loop poles. The dominant pole is the one whose resonance contributes most to
    |y / y_ref| (largest |residue| / |Re lambda|): the driver-vehicle mode, not a wheel-hop or
    heave mode the loop neither excites nor sees."""
    e = eigen(loop.A)
    lam, peak = modal_peaks(loop)
    k = int(np.argmax(peak))
    dom = complex(lam[k])
    wn = abs(dom)
    return LoopPoles(eigen=e, stable=bool(np.all(e.values.real < 0)),
                     dominant_damping=float(-dom.real / wn) if wn > 0 else 0.0, dominant_frequency=float(wn),
                     dominant_pole=dom, least_damping=float(np.min(e.damping)))
