"""Dormand-Prince RK45 with terminal events on plain Python floats (the chain solver's hot loop).

Why this exists: a driveline state has about a dozen entries. For arrays that small,
:func:`scipy.integrate.solve_ivp` spends most of its time in per-step Python and numpy call overhead
(wrappers around every right-hand-side call, ``np.dot`` on 12-element vectors, one dense-output
object and one ``find_active_events`` per step), not in arithmetic. This module runs the *same
algorithm* as ``solve_ivp(method="RK45", events=..., dense_output=True)`` -- the same tableau, initial
step selection, error norm, step-size control and event location (sign change of ``g`` between
step ends, root by ``brentq`` on the step's interpolant, ``xtol = rtol = 4*eps``) -- on Python
lists, so results agree with scipy's to rounding (checked in tests/models/test_rotational.py).

The right-hand side ``fun(t, y) -> list`` and the events ``g(t, y) -> float`` take ``y`` as a list.
Stage derivatives are kept per step so that :func:`dense_states` can evaluate every step's
interpolant in one vectorised pass afterwards (no dense-output object per step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

# Dormand-Prince 5(4) tableau (scipy.integrate.RK45: Dormand & Prince 1980; dense output with
# Shampine's optimal c_6, 1986). A_s are the non-zero leading entries of row s.
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_A2 = 1 / 5
_A3 = (3 / 40, 9 / 40)
_A4 = (44 / 45, -56 / 15, 32 / 9)
_A5 = (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729)
_A6 = (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656)
_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)  # 5th order (B[1] = 0)
_E = (-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40)  # error (E[1] = 0)
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1 / 5  # -1/(error estimator order + 1)
EPS = float(np.finfo(float).eps)


@dataclass
class Segment:
    """One integration from ``t[0]`` to a terminal event or the end time (``status`` 1 or 0; -1 failed)."""

    t: list[float]
    y: list[list[float]]  # the state at each t (the last one at the event, from the interpolant)
    t_old: list[float] = field(default_factory=list)  # per accepted step: start, length, start state,
    h: list[float] = field(default_factory=list)      # and its 7 stage derivatives (for dense output)
    y_old: list[list[float]] = field(default_factory=list)
    K: list[list[list[float]]] = field(default_factory=list)
    nfev: int = 0
    status: int = 0
    event: int | None = None
    message: str = ""


def _rms(v: list[float]) -> float:
    """RMS norm (scipy's ``norm``); ``math.hypot`` is one C call."""
    return math.hypot(*v) / math.sqrt(len(v))


def _interp(t_old: float, h: float, y_old: list[float], K: list[list[float]], t: float) -> list[float]:
    """The step's quartic interpolant ``y_old + h * (K^T P) @ [x, x^2, x^3, x^4]``, ``x = (t - t_old)/h``."""
    x = (t - t_old) / h
    x2 = x * x
    b = (_P @ np.array([x, x2, x2 * x, x2 * x * x])).tolist()  # weights of the 7 stages
    return [y0 + h * (b[0] * k0 + b[2] * k2 + b[3] * k3 + b[4] * k4 + b[5] * k5 + b[6] * k6)
            for y0, k0, k2, k3, k4, k5, k6 in zip(y_old, K[0], K[2], K[3], K[4], K[5], K[6])]


def integrate(fun: Callable[[float, list], list], t0: float, t_bound: float, y0: Sequence[float],
              rtol: float, atol: Sequence[float], max_step: float = math.inf,
              events: Sequence[Callable] = (), directions: Sequence[float] = (),
              n_read: int | None = None) -> Segment:
    """Integrate ``y' = fun(t, y)`` forward from ``t0`` to ``t_bound``; every event is terminal.

    ``n_read``: ``fun`` reads only ``y[:n_read]`` (the other entries are integrals that do not feed
    back, e.g. angles and energies), so the five inner stage states are formed only for those --
    fewer float operations, the same result. ``fun`` must still return every derivative.

    An event ``g`` fires where it changes sign between two step ends in its ``direction``
    (+1 rising, -1 falling, 0 either, as in ``solve_ivp``); the earliest root ends the segment.
    """
    y = [float(v) for v in y0]
    atol = [float(a) for a in atol]
    rtol = max(float(rtol), 100 * EPS)  # as scipy's validate_tol
    n = len(y)
    seg = Segment(t=[t0], y=[y])
    if n == 0 or t0 == t_bound:
        return seg
    f = fun(t0, y)
    nfev = 1
    # initial step (scipy.integrate._ivp.common.select_initial_step, order 4)
    interval = abs(t_bound - t0)
    scale = [a + abs(v) * rtol for a, v in zip(atol, y)]
    d0 = _rms([v / s for v, s in zip(y, scale)])
    d1 = _rms([v / s for v, s in zip(f, scale)])
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    f1 = fun(t0 + h0, [v + h0 * fv for v, fv in zip(y, f)])
    nfev += 1
    d2 = _rms([(a - b) / s for a, b, s in zip(f1, f, scale)]) / h0
    h1 = max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15 else (0.01 / max(d1, d2)) ** (1 / 5)
    h_abs = min(100 * h0, h1, interval, max_step)

    g = [ev(t0, y) for ev in events]
    rising = [d >= 0 for d in directions]
    falling = [d <= 0 for d in directions]
    t = t0
    ay = [abs(v) for v in y]
    a3a, a3b = _A3
    a4a, a4b, a4c = _A4
    a5a, a5b, a5c, a5d = _A5
    a6a, a6b, a6c, a6d, a6e = _A6
    b0, _, b2, b3, b4, b5 = _B
    e0, _, e2, e3, e4, e5, e6 = _E
    c2, c3, c4, c5 = _C[1:5]
    while True:
        min_step = 10 * abs(math.nextafter(t, math.inf) - t)
        h_abs = max_step if h_abs > max_step else min_step if h_abs < min_step else h_abs
        rejected = False
        yr = y if n_read is None else y[:n_read]
        while True:  # one accepted step (scipy RungeKutta._step_impl)
            if h_abs < min_step:
                seg.status, seg.message = -1, "Required step size is less than spacing between numbers."
                seg.nfev = nfev
                return seg
            t_new = t + h_abs
            if t_new > t_bound:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            k0 = f
            # inner stages (zip stops at the n_read entries of yr)
            k1 = fun(t + c2 * h, [v + h * (_A2 * p) for v, p in zip(yr, k0)])
            k2 = fun(t + c3 * h, [v + h * (a3a * p + a3b * q) for v, p, q in zip(yr, k0, k1)])
            k3 = fun(t + c4 * h, [v + h * (a4a * p + a4b * q + a4c * r) for v, p, q, r in zip(yr, k0, k1, k2)])
            k4 = fun(t + c5 * h, [v + h * (a5a * p + a5b * q + a5c * r + a5d * s)
                                  for v, p, q, r, s in zip(yr, k0, k1, k2, k3)])
            k5 = fun(t + h, [v + h * (a6a * p + a6b * q + a6c * r + a6d * s + a6e * u)
                             for v, p, q, r, s, u in zip(yr, k0, k1, k2, k3, k4)])
            y_new = [v + h * (b0 * p + b2 * r + b3 * s + b4 * u + b5 * w)
                     for v, p, r, s, u, w in zip(y, k0, k2, k3, k4, k5)]
            k6 = fun(t_new, y_new)
            nfev += 6
            # error = h*(E @ K) / (atol + rtol*max(|y|, |y_new|)), RMS norm (h taken out of the sum;
            # a conditional expression instead of max() calls: this line is a tenth of the run time)
            ay_new = [abs(v) for v in y_new]
            err = [(e0 * p + e2 * r + e3 * s + e4 * u + e5 * w + e6 * z) / (a + (v if v > vn else vn) * rtol)
                   for p, r, s, u, w, z, a, v, vn in zip(k0, k2, k3, k4, k5, k6, atol, ay, ay_new)]
            error_norm = abs(h) * _rms(err)
            if error_norm < 1:
                factor = MAX_FACTOR if error_norm == 0 else min(MAX_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT)
            rejected = True
        K = [k0, k1, k2, k3, k4, k5, k6]
        seg.t_old.append(t)
        seg.h.append(h)
        seg.y_old.append(y)
        seg.K.append(K)
        t_prev, y_prev = t, y
        t, y, f, ay = t_new, y_new, k6, ay_new
        if events:
            g_new = [ev(t, y) for ev in events]
            # scipy's find_active_events: rising (a <= 0 <= b) if direction >= 0, falling if <= 0
            active = [i for i, (up, down, a, b) in enumerate(zip(rising, falling, g, g_new))
                      if (up and a <= 0.0 <= b) or (down and a >= 0.0 >= b)]
            if active:
                def on_step(tt, ev):
                    return ev(tt, _interp(t_prev, h, y_prev, K, tt))
                roots = [brentq(on_step, t_prev, t, args=(events[i],), xtol=4 * EPS, rtol=4 * EPS) for i in active]
                k = min(range(len(active)), key=roots.__getitem__)
                t_ev = roots[k]
                seg.t.append(t_ev)
                seg.y.append(_interp(t_prev, h, y_prev, K, t_ev))
                seg.status, seg.event, seg.nfev = 1, active[k], nfev
                return seg
            g = g_new
        seg.t.append(t)
        seg.y.append(y)
        if t >= t_bound:
            seg.nfev = nfev
            return seg


def dense_states(seg: Segment, times: np.ndarray) -> np.ndarray:
    """States (nx, len(times)) at ``times`` inside the segment, from the steps' interpolants, vectorised."""
    if times.size == 0 or not seg.h:
        return np.zeros((len(seg.y[0]), times.size))
    K = np.array(seg.K)  # (steps, 7, nx)
    Q = np.einsum("skn,kj->snj", K, _P)  # (steps, nx, 4)
    t_old = np.array(seg.t_old)
    h = np.array(seg.h)
    k = np.clip(np.searchsorted(t_old, times, side="right") - 1, 0, len(h) - 1)
    x = (times - t_old[k]) / h[k]
    powers = np.cumprod(np.repeat(x[:, None], 4, axis=1), axis=1)  # (points, 4): x, x^2, x^3, x^4
    y = np.array(seg.y_old)[k] + h[k, None] * np.einsum("pnj,pj->pn", Q[k], powers)
    return y.T
