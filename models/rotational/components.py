"""Rotational components with the semantics of ``Modelica.Mechanics.Rotational``.

Sign conventions (written once, valid for every part; MSL ``Interfaces``):

* A flange carries an angle ``phi`` and a torque ``tau``; ``flange.tau`` is the torque acting ON the
  part at that flange. A connection makes the angles equal and the torques sum to zero.
* Two-flange parts connect body ``a`` (flange_a) and body ``b`` (flange_b):
  ``phi_rel = phi_b - phi_a``, ``w_rel = w_b - w_a``, ``flange_b.tau = tau``, ``flange_a.tau = -tau``.
  So a positive ``tau`` pushes body ``a`` forward (+tau) and holds body ``b`` back (-tau).
  Example: a clutch with ``w_rel > 0`` (b faster) has ``tau > 0``: it speeds up a and slows down b.
* A torque source acting on a body gives that body ``+tau`` (``flange.tau = -tau``).
* Every body is an :class:`Inertia` (``J >= 0``; ``J = 0`` is a massless flange, allowed when it is
  rigidly tied to a body with inertia, e.g. the input flange of a gear) or the :class:`Fixed` flange.

Components only hold parameters and equations; :class:`models.rotational.solver.Model` assembles any
set of them and integrates it with event location (see there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

# --------------------------------------------------------------------------------------------
# Signals of time (Modelica.Blocks.Sources): used as clutch commands and torque sources
# --------------------------------------------------------------------------------------------


class Signal:
    """A function of time ``y(t)``, vectorised over a 1-D array ``t``.

    ``breakpoints`` lists the times where ``y`` or its slope jumps; the solver stops and restarts
    there so that no integration step straddles a kink.
    """

    breakpoints: tuple[float, ...] = ()

    def __call__(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def at(self, t: float) -> float:
        """The value at one time (a fast scalar path used inside the integrator)."""
        return float(np.asarray(self(np.array([t], dtype=float))).ravel()[0])


@dataclass
class Constant(Signal):
    """``y = k``."""

    k: float

    def __call__(self, t):
        return np.full(np.shape(t), float(self.k))

    def at(self, t: float) -> float:
        return float(self.k)


@dataclass
class Step(Signal):
    """``y = offset + (0 if t < start_time else height)``."""

    height: float = 1.0
    start_time: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        self.breakpoints = (float(self.start_time),)

    def __call__(self, t):
        return self.offset + np.where(np.asarray(t) < self.start_time, 0.0, self.height)

    def at(self, t: float) -> float:
        return self.offset + (0.0 if t < self.start_time else self.height)


@dataclass
class Ramp(Signal):
    """``y = offset + height*clip((t - start_time)/duration, 0, 1)`` (``duration = 0``: a step)."""

    height: float = 1.0
    duration: float = 1.0
    start_time: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        self.breakpoints = (float(self.start_time), float(self.start_time + self.duration))

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        if self.duration <= 0.0:
            return self.offset + np.where(t < self.start_time, 0.0, self.height)
        return self.offset + self.height * np.clip((t - self.start_time) / self.duration, 0.0, 1.0)

    def at(self, t: float) -> float:
        if self.duration <= 0.0:
            return self.offset + (0.0 if t < self.start_time else self.height)
        u = (t - self.start_time) / self.duration
        return self.offset + self.height * (0.0 if u < 0.0 else 1.0 if u > 1.0 else u)


@dataclass
class Sine(Signal):
    """``y = offset + (0 if t < start_time else amplitude*sin(2*pi*f*(t - start_time) + phase))``."""

    amplitude: float = 1.0
    f: float = 1.0
    phase: float = 0.0
    offset: float = 0.0
    start_time: float = 0.0

    def __post_init__(self) -> None:
        self.breakpoints = (float(self.start_time),) if self.start_time > 0 else ()

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        wave = self.amplitude * np.sin(2 * np.pi * self.f * (t - self.start_time) + self.phase)
        return self.offset + np.where(t < self.start_time, 0.0, wave)

    def at(self, t: float) -> float:
        if t < self.start_time:
            return self.offset
        return self.offset + self.amplitude * math.sin(2 * math.pi * self.f * (t - self.start_time) + self.phase)


@dataclass
class TimeTable(Signal):
    """Linear interpolation in a table ``(times, values)``; constant outside it."""

    times: Sequence[float]
    values: Sequence[float]

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        self.values = np.asarray(self.values, dtype=float)
        if self.times.ndim != 1 or self.times.shape != self.values.shape or np.any(np.diff(self.times) < 0):
            raise ValueError("TimeTable needs equally long 1-D times (non-decreasing) and values")
        self.breakpoints = tuple(float(x) for x in self.times)

    def __call__(self, t):
        return np.interp(t, self.times, self.values)


@dataclass
class Function(Signal):
    """Any function of time ``y = func(t)`` (must accept a numpy array); list its kinks in ``breakpoints``."""

    func: Callable[[np.ndarray], np.ndarray]
    kinks: Sequence[float] = ()

    def __post_init__(self) -> None:
        self.breakpoints = tuple(float(x) for x in self.kinks)

    def __call__(self, t):
        return np.broadcast_to(np.asarray(self.func(np.asarray(t, dtype=float)), dtype=float), np.shape(t))


def as_signal(value: float | Signal | Callable) -> Signal:
    if isinstance(value, Signal):
        return value
    if callable(value):
        return Function(value)
    return Constant(float(value))


# --------------------------------------------------------------------------------------------
# Bodies
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class Inertia:
    """Rigid rotating body (``Components/Inertia.mo``).

    $$\\varphi = \\varphi_a = \\varphi_b,\\quad \\omega = \\dot\\varphi,\\quad
    J\\,\\dot\\omega = \\tau_a + \\tau_b$$

    ``J = 0`` makes a massless flange (e.g. between a spring and a gear); it must be rigidly tied to
    a body with inertia. ``phi``/``w`` are the start values.
    """

    name: str
    J: float
    phi: float = 0.0
    w: float = 0.0

    def __post_init__(self) -> None:
        if not (self.J >= 0.0 and math.isfinite(self.J)):
            raise ValueError(f"{self.name}: J must be finite and >= 0, got {self.J}")


@dataclass(eq=False)
class Fixed:
    """Fixed flange (``Components/Fixed.mo``): ``phi = phi0``, ``w = 0``; it takes any torque."""

    name: str = "fixed"
    phi0: float = 0.0


Body = Inertia | Fixed

# --------------------------------------------------------------------------------------------
# Two-flange parts
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class IdealGear:
    """Ideal gear without inertia (``Components/IdealGear.mo``).

    $$\\varphi_a = i\\,\\varphi_b,\\qquad 0 = i\\,\\tau_a + \\tau_b$$

    An inertia $J_b$ on side b seen from side a is $J_b/i^2$. ``Result.tau`` reports ``flange_b.tau``.
    """

    name: str
    a: Body
    b: Body
    ratio: float

    def __post_init__(self) -> None:
        if not (self.ratio != 0.0 and math.isfinite(self.ratio)):
            raise ValueError(f"{self.name}: ratio must be finite and non-zero")


@dataclass(eq=False)
class SpringDamper:
    """Linear spring and damper in parallel (``Components/SpringDamper.mo``).

    $$\\tau_c = c\\,(\\varphi_{rel} - \\varphi_{rel0}),\\quad \\tau_d = d\\,\\omega_{rel},\\quad
    \\tau = \\tau_c + \\tau_d,\\quad P_{loss} = \\tau_d\\,\\omega_{rel}$$
    """

    name: str
    a: Body
    b: Body
    c: float
    d: float = 0.0
    phi_rel0: float = 0.0

    def __post_init__(self) -> None:
        if not (self.c >= 0.0 and self.d >= 0.0):
            raise ValueError(f"{self.name}: c and d must be >= 0")


@dataclass(eq=False)
class ElastoBacklash:
    """Spring-damper with backlash (``Components/ElastoBacklash.mo``), total gap ``b``.

    With $\\varphi_{diff} = \\varphi_{rel} - \\varphi_{rel0}$ and $b_{max} = b/2 = -b_{min}$:

    $$\\tau_c = \\begin{cases} c(\\varphi_{diff} - b_{max}) & \\varphi_{diff} > b_{max}\\\\
    c(\\varphi_{diff} - b_{min}) & \\varphi_{diff} < b_{min}\\\\ 0 & \\text{inside the gap}\\end{cases}
    \\qquad \\tau_d = d\\,\\omega_{rel}$$

    In contact on the + side: $\\tau = 0$ if $\\tau_c + \\tau_d \\le 0$ (a contact never pulls), else
    $\\tau = \\tau_c + \\min(\\tau_c, \\tau_d)$ (so $|\\tau_d| \\le |\\tau_c|$ and the torque rises from 0
    at first contact). The - side is the mirror image with $\\max$. Inside the gap $\\tau = 0$.
    $b \\le 10^{-10}$ gives a plain spring-damper. The loss power is
    $P_{loss} = (\\tau - \\tau_c)\\,\\omega_{rel}$ ($= \\min(\\tau_c,\\tau_d)\\,\\omega_{rel}$ in pushing
    contact; when the contact would pull, the spring's energy is released without doing work and is
    counted as lost, which keeps the energy balance closed).
    """

    name: str
    a: Body
    b: Body
    c: float
    d: float = 0.0
    backlash: float = 0.0
    phi_rel0: float = 0.0

    def __post_init__(self) -> None:
        if not (self.c > 0.0 and self.d >= 0.0 and self.backlash >= 0.0):
            raise ValueError(f"{self.name}: need c > 0, d >= 0, backlash >= 0")


@dataclass(eq=False)
class Clutch:
    """Dry friction clutch (``Components/Clutch.mo`` with ``Interfaces/PartialFriction.mo``).

    $$f_n = f_{n,max}\\,u(t),\\quad \\tau_0 = \\mu_0\\,c_{geo}\\,f_n,\\quad
    \\tau_{0,max} = \\text{peak}\\cdot\\tau_0$$

    Modes (MSL values): Backward = -1, Stuck = 0, Forward = +1, Free = 2.

    * Free ($f_n \\le 0$): $\\tau = 0$.
    * Sliding: $\\tau = \\text{sign}(\\omega_{rel})\\,\\mu(|\\omega_{rel}|)\\,c_{geo}\\,f_n$,
      $P_{loss} = \\tau\\,\\omega_{rel} \\ge 0$.
    * Stuck: $\\omega_{rel} = 0$ is a constraint and $\\tau$ is whatever the torque balance needs.
    * Sliding -> Stuck when $\\omega_{rel}$ reaches 0 and the needed torque is within
      $\\tau_{0,max}$ (else it slides on in the other direction); Stuck -> sliding (breakaway) when
      the needed torque exceeds $\\tau_{0,max}$, in the direction of that torque.

    ``mu`` is a number or a table ``[[w_rel, mu], ...]`` (w_rel >= 0, linear, extrapolated from the
    last two points); ``f_normalized`` is a number or a :class:`Signal` in 0..1.
    """

    name: str
    a: Body
    b: Body
    fn_max: float
    mu: float | Sequence[Sequence[float]] = 0.5
    cgeo: float = 1.0
    peak: float = 1.0
    f_normalized: float | Signal | Callable = 1.0

    def __post_init__(self) -> None:
        if not (self.fn_max >= 0.0 and self.cgeo >= 0.0 and self.peak >= 1.0):
            raise ValueError(f"{self.name}: need fn_max >= 0, cgeo >= 0, peak >= 1")
        self.f_normalized = as_signal(self.f_normalized)
        table = np.atleast_2d(np.asarray(self.mu, dtype=float))
        if table.size == 1:
            table = np.array([[0.0, float(table.ravel()[0])]])
        if table.shape[1] != 2 or np.any(np.diff(table[:, 0]) <= 0) or table[0, 0] != 0.0:
            raise ValueError(f"{self.name}: mu table must be [[0, mu0], [w1, mu1], ...] with rising w")
        self.mu_table = table

    @property
    def mu0(self) -> float:
        return float(self.mu_table[0, 1])

    def mu_of(self, w: np.ndarray) -> np.ndarray:
        """mu(|w_rel|) from the table, extrapolated linearly past its last point."""
        tab = self.mu_table
        w = np.abs(w)
        if tab.shape[0] == 1:
            return np.full(np.shape(w), tab[0, 1])
        slope = (tab[-1, 1] - tab[-2, 1]) / (tab[-1, 0] - tab[-2, 0])
        return np.where(w > tab[-1, 0], tab[-1, 1] + slope * (w - tab[-1, 0]), np.interp(w, tab[:, 0], tab[:, 1]))

    def mu_at(self, w: float) -> float:
        tab = self.mu_table
        if tab.shape[0] == 1:
            return float(tab[0, 1])
        return float(self.mu_of(np.array([w]))[0])

    def capacity(self, t: np.ndarray) -> np.ndarray:
        """Sliding torque at w_rel = 0, ``tau0 = mu0*cgeo*fn`` (N*m)."""
        return self.mu0 * self.cgeo * self.fn_max * np.clip(self.f_normalized(t), 0.0, None)


def Brake(name: str, body: Body, ground: Fixed, **kw) -> Clutch:
    """A clutch between a body and the fixed flange acts as a brake (``Components/Brake.mo``)."""
    return Clutch(name, body, ground, **kw)


# --------------------------------------------------------------------------------------------
# Torque sources on one body (the body receives +tau)
# --------------------------------------------------------------------------------------------


@dataclass(eq=False)
class Torque:
    """External torque on ``body``: ``tau = signal(t)`` (``Sources/Torque.mo``); the body gets +tau."""

    name: str
    body: Body
    signal: float | Signal | Callable = 0.0

    def __post_init__(self) -> None:
        self.signal = as_signal(self.signal)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return self.signal.breakpoints

    def torque(self, t: np.ndarray, w: np.ndarray) -> np.ndarray:
        return self.signal(t)

    def torque_at(self, t: float, w: float) -> float:
        return self.signal.at(t)


def ConstantTorque(name: str, body: Body, tau: float) -> Torque:
    """``tau = const`` (``Sources/ConstantTorque.mo``)."""
    return Torque(name, body, Constant(tau))


def RampTorque(name: str, body: Body, height: float, duration: float, start_time: float = 0.0,
               offset: float = 0.0) -> Torque:
    """Torque ramped from ``offset`` to ``offset + height`` over ``duration``."""
    return Torque(name, body, Ramp(height, duration, start_time, offset))


def TableTorque(name: str, body: Body, times: Sequence[float], values: Sequence[float]) -> Torque:
    """Torque interpolated linearly in a time table."""
    return Torque(name, body, TimeTable(times, values))


@dataclass(eq=False)
class SpeedDependentTorque:
    """External torque that depends on the body speed (and time): ``tau = func(t, w)``.

    ``func`` must accept numpy arrays and be continuous in ``w`` (the solver does not locate events
    of it).
    """

    name: str
    body: Body
    func: Callable[[np.ndarray, np.ndarray], np.ndarray]
    breakpoints: tuple[float, ...] = ()

    def torque(self, t: np.ndarray, w: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.func(t, w), dtype=float), np.shape(w))

    def torque_at(self, t: float, w: float) -> float:
        return float(self.func(t, w))


def QuadraticSpeedDependentTorque(name: str, body: Body, tau_nominal: float, w_nominal: float,
                                  torque_direction: bool = True) -> SpeedDependentTorque:
    """``Sources/QuadraticSpeedDependentTorque.mo``.

    ``tau = tau_nominal*(w/w_nominal)^2`` if ``torque_direction`` else
    ``tau = tau_nominal*sign(w)*(w/w_nominal)^2`` (use a negative ``tau_nominal`` to brake: drag).
    """
    if torque_direction:
        return SpeedDependentTorque(name, body, lambda t, w: tau_nominal * (w / w_nominal) ** 2)
    return SpeedDependentTorque(name, body, lambda t, w: tau_nominal * w * abs(w) / w_nominal**2)


@dataclass(eq=False)
class Differential:
    """Open differential without inertia or losses (as ``IdealPlanetary(ratio = -2)``: ring = carrier).

    $$2\\,\\omega_c = \\omega_l + \\omega_r,\\qquad \\tau_l = \\tau_r = -\\tfrac{1}{2}\\,\\tau_c$$

    The carrier (driven, e.g. by the final drive) splits its torque equally between the left and right
    outputs, whatever their speeds; a clutch between the outputs makes it a limited-slip differential.
    """

    name: str
    carrier: Body
    left: Body
    right: Body


Element = IdealGear | SpringDamper | ElastoBacklash | Clutch
Source = Torque | SpeedDependentTorque

BACKLASH_EPS = 1e-10  # |b| below this: plain spring-damper (MSL bEps)

__all__ = [
    "Signal", "Constant", "Step", "Ramp", "Sine", "TimeTable", "Function", "as_signal",
    "Inertia", "Fixed", "IdealGear", "SpringDamper", "ElastoBacklash", "Clutch", "Brake",
    "Torque", "ConstantTorque", "RampTorque", "Differential", "TableTorque", "SpeedDependentTorque",
    "QuadraticSpeedDependentTorque", "BACKLASH_EPS",
]

