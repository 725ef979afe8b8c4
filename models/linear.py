"""Trim, linearisation, eigen-analysis, frequency responses and the Dymola ``dslin.mat`` format.

A nonlinear model here is a pair of flat functions ``f(x, u) -> dx/dt`` and ``g(x, u) -> y`` over
numpy arrays. This module

- trims it: solves ``f(x, u) = 0`` for the free states (``scipy.optimize.root``) and reports the
  residual ``max |f(x0, u0)|``;
- linearises it about ``(x0, u0)`` by central differences with step control (below), giving a
  python-control ``StateSpace`` with state, input and output names;
- reports its eigenvalues with damping ratio and undamped natural frequency;
- gives Bode data (magnitude in dB, phase in degrees, unwrapped) through python-control;
- writes and reads ``dslin.mat`` exactly as Dymola does (MATLAB v4 through ``scipy.io``, checked
  byte for byte against a file Dymola wrote, see tests/models/test_linear.py).

Why central differences are hand-written: scipy has no Jacobian-with-error-estimate for a vector
function of a vector (``scipy.differentiate.jacobian`` exists only from scipy 1.15 and evaluates the
function on stacked arrays, which our scalar-loop right-hand sides do not accept cheaply). The step
control is Richardson's: per column, the central difference with steps h and h/2 is combined to
O(h^4) and the difference of the two estimates is the error estimate; a column whose estimate is
large relative to its entries is retried with a smaller step.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import control
import numpy as np
import scipy.io
from scipy.optimize import root

RHS = Callable[[np.ndarray, np.ndarray], np.ndarray]


# --------------------------------------------------------------------------------------------
# Trim
# --------------------------------------------------------------------------------------------


@dataclass
class TrimResult:
    x: np.ndarray
    u: np.ndarray
    residual: float  # max |f(x, u)| over every state derivative
    success: bool
    message: str


def trim(f: RHS, x0: np.ndarray, u0: np.ndarray, free: Sequence[int] | None = None, tol: float = 1e-8,
         scale: np.ndarray | None = None, vectorized: bool = False) -> TrimResult:
    """A steady state: solve ``f(x, u0)[free] = 0`` for ``x[free]`` from the guess ``x0``.

    States not in ``free`` stay at their guess (e.g. positions, heading, which do not settle); the
    reported residual is still over every derivative that is not a position's (the caller passes
    ``free`` as the states whose derivative must vanish). ``scale`` rescales the unknowns (typical
    magnitudes) so that one tolerance fits metres, radians and newtons alike.
    """
    x0 = np.asarray(x0, dtype=float).copy()
    u0 = np.asarray(u0, dtype=float)
    idx = np.arange(x0.size) if free is None else np.asarray(free, dtype=int)
    s = np.ones(idx.size) if scale is None else np.asarray(scale, dtype=float)[idx]

    def residual(z: np.ndarray) -> np.ndarray:
        if z.ndim == 2:  # columns of unknowns (vectorized f)
            x = np.repeat(x0[:, None], z.shape[1], axis=1)
            x[idx] = z * s[:, None]
            return f(x, u0)[idx]
        x = x0.copy()
        x[idx] = z * s
        return f(x, u0)[idx]

    jac = (lambda z: jacobian(residual, z, vectorized=True).J) if vectorized else None
    sol = root(residual, x0[idx] / s, method="hybr", jac=jac, options={"xtol": 1e-13})
    x = x0.copy()
    x[idx] = sol.x * s
    # polish with Newton steps on the finite-difference Jacobian: hybr stops at its xtol, the bar is
    # on the residual
    for _ in range(5):
        r = f(x, u0)[idx]
        if np.max(np.abs(r)) <= tol * 1e-2:
            break
        J = jacobian(residual, x[idx] / s, vectorized=vectorized).J / s[None, :]
        try:
            x[idx] = x[idx] - np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            break
    res = float(np.max(np.abs(f(x, u0)[idx])))
    return TrimResult(x=x, u=u0.copy(), residual=res, success=res <= tol, message=str(sol.message))


# --------------------------------------------------------------------------------------------
# Jacobians by central differences with step control
# --------------------------------------------------------------------------------------------


@dataclass
class Jacobian:
    J: np.ndarray
    error: np.ndarray  # per-entry error estimate (|D(h) - D(h/2)| / 15 for the Richardson value)
    steps: np.ndarray  # the step used per column


def jacobian(fun: Callable[[np.ndarray], np.ndarray], z0: np.ndarray, rel_step: float = 1e-4,
             typical: np.ndarray | None = None, max_halvings: int = 3, vectorized: bool = False) -> Jacobian:
    """dfun/dz at z0: Richardson-extrapolated central differences.

    The step of column j is ``rel_step * max(|z_j|, typical_j)``; with h and h/2 the O(h^2) errors
    cancel (``(4 D(h/2) - D(h)) / 3``). When the two estimates disagree by more than 1e-6 of the
    column's size the step is divided by 4 (up to ``max_halvings`` times) and the best column kept.
    ``vectorized``: ``fun`` takes points as the columns of an (n, k) array and returns (m, k), so
    every perturbed point of a round is one call.
    """
    z0 = np.asarray(z0, dtype=float)
    n = z0.size
    typ = np.ones_like(z0) if typical is None else np.asarray(typical, dtype=float)
    f0 = np.asarray(fun(z0[:, None])[:, 0] if vectorized else fun(z0), dtype=float)
    J = np.zeros((f0.size, n))
    err = np.full_like(J, np.inf)
    steps = rel_step * np.maximum(np.abs(z0), typ)
    used = steps.copy()
    pending = np.arange(n)
    for _ in range(max_halvings + 1):
        k = pending.size
        # columns: +h, -h, +h/2, -h/2 for every pending j
        offsets = np.concatenate([steps[pending], -steps[pending], steps[pending] / 2, -steps[pending] / 2])
        rows = np.tile(pending, 4)
        Z = np.repeat(z0[:, None], 4 * k, axis=1)
        Z[rows, np.arange(4 * k)] += offsets
        F = (np.asarray(fun(Z), dtype=float) if vectorized
             else np.column_stack([np.asarray(fun(Z[:, c]), dtype=float) for c in range(4 * k)]))
        h = steps[pending]
        d1 = (F[:, :k] - F[:, k:2 * k]) / (2 * h)
        d2 = (F[:, 2 * k:3 * k] - F[:, 3 * k:]) / h
        col = (4 * d2 - d1) / 3
        e = np.abs(d2 - d1) / 15
        better = np.max(e, axis=0) < np.max(err[:, pending], axis=0)
        J[:, pending[better]] = col[:, better]
        err[:, pending[better]] = e[:, better]
        used[pending[better]] = h[better]
        size = np.maximum(np.max(np.abs(col), axis=0), 1e-300)
        pending = pending[np.max(e, axis=0) > 1e-6 * size]
        if pending.size == 0:
            break
        steps[pending] /= 4
    return Jacobian(J=J, error=err, steps=used)


# --------------------------------------------------------------------------------------------
# Linearisation
# --------------------------------------------------------------------------------------------


@dataclass
class Eigen:
    values: np.ndarray  # complex
    damping: np.ndarray  # -Re / |lambda| (1 for a real stable pole, -1 for a real unstable one)
    natural_frequency: np.ndarray  # |lambda| in rad/s


def eigen(A: np.ndarray) -> Eigen:
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    order = np.lexsort((lam.imag, -lam.real))  # least stable first
    lam = lam[order]
    wn = np.abs(lam)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(wn > 0, -lam.real / np.where(wn > 0, wn, 1.0), -1.0)  # a zero pole counts as undamped-unstable edge
    zeta = np.where(wn > 0, zeta, 0.0)
    return Eigen(values=lam, damping=zeta, natural_frequency=wn)


@dataclass
class Linearisation:
    sys: control.StateSpace
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    error: float  # largest Richardson error estimate relative to the largest entry of [A B; C D]

    @property
    def eigen(self) -> Eigen:
        return eigen(self.sys.A)


def linearise(f: RHS, g: Callable[[np.ndarray, np.ndarray], np.ndarray], x0: np.ndarray, u0: np.ndarray,
              states: Sequence[str], inputs: Sequence[str], outputs: Sequence[str],
              x_typical: np.ndarray | None = None, u_typical: np.ndarray | None = None,
              rel_step: float = 1e-4, vectorized: bool = False) -> Linearisation:
    """A, B, C, D of ``dx/dt = f(x, u)``, ``y = g(x, u)`` about (x0, u0) as a named StateSpace.

    ``vectorized``: f and g accept states and inputs as columns ((nx, k), (nu, k)).
    """
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)
    nx, nu = x0.size, u0.size
    z0 = np.concatenate([x0, u0])
    typ = np.concatenate([np.ones(nx) if x_typical is None else x_typical,
                          np.ones(nu) if u_typical is None else u_typical])

    def both(z: np.ndarray) -> np.ndarray:
        x, u = z[:nx], z[nx:]
        return np.concatenate([f(x, u), g(x, u)])

    jac = jacobian(both, z0, rel_step=rel_step, typical=typ, vectorized=vectorized)
    J = jac.J
    A, B, C, D = J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]
    sys = control.ss(A, B, C, D, states=list(states), inputs=list(inputs), outputs=list(outputs))
    rel_err = float(np.max(jac.error) / max(np.max(np.abs(J)), 1e-300))
    return Linearisation(sys=sys, x0=x0, u0=u0, y0=np.asarray(g(x0, u0), dtype=float), error=rel_err)


def dc_gain(sys: control.StateSpace) -> np.ndarray:
    """Steady-state gain D - C A^-1 B (solve, not inverse)."""
    return sys.D - sys.C @ np.linalg.solve(sys.A, sys.B)


def low_frequency_delay(sys: control.StateSpace) -> np.ndarray:
    """Group delay -d(phase)/d(omega) at omega -> 0 of each input-output pair, in s: with
    H(s) = D + C (sI - A)^-1 B, H(0) = D - C A^-1 B and H'(0) = -C A^-2 B, so tau = -H'(0) / H(0).
    A property of the system (no frequency grid): the low-frequency phase is -tau omega."""
    a_inv_b = np.linalg.solve(sys.A, sys.B)
    h0 = sys.D - sys.C @ a_inv_b
    h1 = -sys.C @ np.linalg.solve(sys.A, a_inv_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(h0 != 0, -h1 / h0, np.nan)


def subsystem(sys: control.StateSpace, inputs: Sequence[str], outputs: Sequence[str]) -> control.StateSpace:
    """The named inputs and outputs of ``sys`` (the state vector is kept)."""
    iu = [sys.input_labels.index(n) for n in inputs]
    iy = [sys.output_labels.index(n) for n in outputs]
    return control.ss(sys.A, sys.B[:, iu], sys.C[iy, :], sys.D[np.ix_(iy, iu)], states=list(sys.state_labels),
                      inputs=list(inputs), outputs=list(outputs))


# --------------------------------------------------------------------------------------------
# Frequency responses
# --------------------------------------------------------------------------------------------


def channel_response(sys: control.StateSpace, omega: np.ndarray, input: int = 0, output: int = 0) -> np.ndarray:
    """H(j w) = C (j w I - A)^-1 B + D of one channel at every w.

    Hand-written for speed, in modal form: with A = V diag(lambda) V^-1,
    H(j w) = sum_k (C v_k)(w_k^T B) / (j w - lambda_k) + D, which is O(n) per frequency (0.1 ms
    for 31 states and 500 points here, against ~20-40 ms for python-control's per-frequency solve).
    When the eigenvectors are ill-conditioned (cond(V) > 1e8, a nearly defective A) the modal sum
    loses accuracy, and python-control's ``frequency_response`` is used instead.
    tests/models/test_linear.py checks the two against each other.
    """
    A = np.asarray(sys.A, dtype=float)
    d = float(np.asarray(sys.D, dtype=float)[output, input])
    omega = np.asarray(omega, dtype=float)
    if A.shape[0] == 0:
        return np.full(omega.shape, d, dtype=complex)
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8:
        residue = (np.asarray(sys.C, dtype=float)[output, :] @ V) * np.linalg.solve(V, np.asarray(sys.B, dtype=float)[:, input])
        return (residue[None, :] / (1j * omega[:, None] - lam[None, :])).sum(axis=1) + d
    return np.asarray(control.frequency_response(sys[output, input], omega).complex).reshape(-1)


@dataclass
class Bode:
    omega: np.ndarray  # rad/s
    magnitude_db: np.ndarray
    phase_deg: np.ndarray  # unwrapped, continuous from the low-frequency end


def bode(sys: control.StateSpace, omega: np.ndarray, input: int | str = 0, output: int | str = 0) -> Bode:
    """Magnitude (dB) and unwrapped phase (deg) of one channel of ``sys`` at ``omega`` (rad/s).

    The phase starts on the branch of the steady-state gain (0 deg for a positive gain, -180 for a
    negative one), as MATLAB's ``bode`` shows it.
    """
    i = sys.input_labels.index(input) if isinstance(input, str) else input
    o = sys.output_labels.index(output) if isinstance(output, str) else output
    omega = np.asarray(omega, dtype=float)
    h = channel_response(sys, omega, i, o)
    mag = 20 * np.log10(np.maximum(np.abs(h), 1e-300))
    phase = np.unwrap(np.angle(h))
    # put the lowest frequency on the principal branch (-180, 180]
    phase -= 2 * np.pi * np.round((phase[0] - np.angle(h[0])) / (2 * np.pi))
    if h[0].real < 0 and phase[0] > 0:  # a negative gain starts near -180 deg, as MATLAB draws it
        phase -= 2 * np.pi
    return Bode(omega=omega, magnitude_db=mag, phase_deg=np.degrees(phase))


# --------------------------------------------------------------------------------------------
# dslin.mat (Dymola's linearisation result)
# --------------------------------------------------------------------------------------------

DSLIN_CLASS = ("AlinearSystem", "1.0", "Generated by Dymosim", "binNormal")


def char_matrix(rows: Sequence[str]) -> np.ndarray:
    """Dymola's char layout: rows as wide as the longest, a shorter row ends in NUL then spaces."""
    width = max(1, max(len(r) for r in rows))
    a = np.full((len(rows), width), " ", dtype="U1")
    for i, r in enumerate(rows):
        text = r + ("\0" if len(r) < width else "")
        for j, c in enumerate(text):
            a[i, j] = c
    return a


def _char_rows(a: np.ndarray) -> list[str]:
    a = np.atleast_2d(np.asarray(a))
    out = []
    for row in a:
        text = "".join(str(c) if str(c) else "\0" for c in row)
        out.append(text.split("\0", 1)[0].rstrip())
    return out


def write_dslin(target: str | Path | io.BytesIO, sys: control.StateSpace) -> None:
    """Write ``sys`` as Dymola's dslin.mat: MATLAB v4 with Aclass, nx (int32), ABCD, xuyName."""
    for label in (*sys.state_labels, *sys.input_labels, *sys.output_labels):
        try:
            label.encode("latin-1")
        except UnicodeEncodeError:
            raise ValueError(f"name {label!r} is not latin-1 (MATLAB v4 char matrices are 8-bit)") from None
    abcd = np.block([[sys.A, sys.B], [sys.C, sys.D]]).astype(float)
    names = [*sys.state_labels, *sys.input_labels, *sys.output_labels]
    scipy.io.savemat(target, {"Aclass": char_matrix(DSLIN_CLASS), "nx": np.array([[sys.nstates]], dtype=np.int32),
                              "xuyName": char_matrix(names), "ABCD": abcd}, format="4")


def read_dslin(source: str | Path | io.BytesIO) -> control.StateSpace:
    """Read a dslin.mat (Dymola or :func:`write_dslin`) into a named StateSpace.

    Follows ModelicaRes ``readlin`` (which replaces Dymola's tloadlin.m): check Aclass, transpose
    everything when it says "binTrans", split ABCD at nx.
    """
    d = scipy.io.loadmat(source, chars_as_strings=False)
    missing = [k for k in ("Aclass", "nx", "ABCD", "xuyName") if k not in d]
    if missing:
        raise ValueError(f"not a dslin file: missing {', '.join(missing)}")
    aclass = _char_rows(d["Aclass"])
    trans = len(aclass) > 3 and aclass[3] == "binTrans"
    if aclass[0] != "AlinearSystem" and not (trans and _char_rows(d["Aclass"].T)[0] == "AlinearSystem"):
        raise ValueError(f"not a dslin file: Aclass starts with {aclass[0]!r}")
    abcd = np.atleast_2d(np.asarray(d["ABCD"], dtype=float))
    names_raw = d["xuyName"]
    if trans:
        abcd, names_raw = abcd.T, names_raw.T
    nx = int(np.asarray(d["nx"]).reshape(-1)[0])
    nu = abcd.shape[1] - nx
    ny = abcd.shape[0] - nx
    names = _char_rows(names_raw)
    A, B, C, D = abcd[:nx, :nx], abcd[:nx, nx:], abcd[nx:, :nx], abcd[nx:, nx:]
    return control.ss(A, B, C, D, states=names[:nx], inputs=names[nx:nx + nu], outputs=names[nx + nu:nx + nu + ny])


def dslin_bytes(sys: control.StateSpace) -> bytes:
    buf = io.BytesIO()
    write_dslin(buf, sys)
    return buf.getvalue()
