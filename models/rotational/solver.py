"""Assemble any set of rotational components and simulate it with event location.

Usage::

    from models.rotational import Model, Inertia, Clutch, ConstantTorque, Ramp
    engine = Inertia("engine", J=0.25, w=200.0)
    vehicle = Inertia("vehicle", J=1.2)
    model = Model([engine, vehicle,
                   ConstantTorque("Me", engine, 150.0),
                   Clutch("clutch", engine, vehicle, fn_max=1000.0, mu=0.25, f_normalized=Ramp(1, 0.5))])
    res = model.simulate(t_end=3.0, dt_out=1e-3)
    res.w("engine"), res.tau("clutch"), res.mode("clutch"), res.energy("clutch"), res.events

How it works (a hybrid simulation, no regularisation, no fixed step):

* Rigid connections -- every :class:`IdealGear` and every *stuck* clutch -- merge bodies into
  groups. A group moves with one acceleration: with kinematic ratios ``r_k`` (``w_k = r_k*w_root``)
  ``J_g = sum r_k^2 J_k`` and ``a_k = r_k * (sum_j r_j T_j) / J_g``, where ``T_j`` are the torques of
  sources, compliant parts and sliding/free clutches on body ``j``. A group holding the
  :class:`Fixed` flange does not move. The constraint torque of a stuck clutch or a gear is found by
  cutting the group's tree at that part: ``sum_{k in subtree} r_k (J_k a_k - T_k) = r_q * tau_q``.
* In each mode the right-hand side ``f(t, x)`` is a handful of scalar equations on the flat state
  ``x = [w (bodies), phi_rel (compliant parts), phi (bodies), dissipated energy (compliant parts,
  clutches), work (sources)]``, generated as straight-line Python per mode (:meth:`Model._make_rhs`)
  and integrated by Dormand-Prince RK45 with event location -- :mod:`models.rotational._rk45`, the
  algorithm of ``scipy.integrate.solve_ivp(method="RK45")`` without its per-step overhead; any
  other ``method`` goes through :func:`scipy.integrate.solve_ivp`.
* Events end a segment: a sliding clutch's ``w_rel = 0``; a stuck clutch's needed torque reaching
  ``tau0_max``; ``f_normalized`` reaching 0 or becoming > 0; a backlash gap edge
  ``|phi_diff| = b/2``; and the breakpoints (kinks) of every signal. At each restart the modes are
  made consistent (a clutch that would need more than ``tau0_max`` to stay stuck slides on in the
  direction of that torque), group speeds are set to their momentum-conserving common value, and
  integration continues.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from models.rotational import _rk45
from models.rotational.components import (
    BACKLASH_EPS,
    Clutch,
    Constant,
    Differential,
    ElastoBacklash,
    Fixed,
    IdealGear,
    Inertia,
    SpeedDependentTorque,
    SpringDamper,
    Torque,
)

BACKWARD, STUCK, FORWARD, FREE = -1, 0, 1, 2
MODE_NAMES = {BACKWARD: "backward", STUCK: "stuck", FORWARD: "forward", FREE: "free"}
F_EPS = 1e-10  # f_normalized at or below this: the clutch is free
MAX_ZERO_SEGMENTS = 200
_RHS_CODE: dict[str, Any] = {}  # compiled right-hand sides by source text (see Model._make_rhs)


class ModelError(ValueError):
    """The component set cannot be simulated (a massless body, a rigid loop, chattering...)."""


@dataclass
class _Mode:
    """Everything precomputed for one combination of clutch modes."""

    key: tuple[int, ...]
    M: np.ndarray  # a = M @ T
    sliding: list[int]  # clutch indices that slide
    slide_sign: np.ndarray
    stuck: list[int]
    N_stuck: np.ndarray  # tau_stuck = N_stuck @ (J0*a - T)
    N_gear: np.ndarray  # flange_b.tau of gears = N_gear @ (J0*a - T)
    groups: list[list[int]]
    ratios: np.ndarray
    group_J: list[float]
    grounded: list[bool]
    # sliding clutches whose two sides the rest of the mode ties rigidly (a brake beside a stuck one):
    # w_rel stays 0, so they cannot re-stick or slip on; they give their sliding torque (see _settle)
    held: frozenset[int] = frozenset()
    # groups joined by differentials: (members, momentum projection on them, the rigid groups merged)
    general: list = field(default_factory=list)


@dataclass
class Result:
    """Time histories of every component. Arrays have one column per output time ``t``."""

    t: np.ndarray
    body_names: list[str]
    w_: np.ndarray
    phi_: np.ndarray
    a_: np.ndarray
    element_names: list[str]
    tau_: dict[str, np.ndarray]
    w_rel_: dict[str, np.ndarray]
    phi_rel_: dict[str, np.ndarray]
    mode_: dict[str, np.ndarray]
    energy_: dict[str, np.ndarray]
    kinetic: np.ndarray
    potential: np.ndarray
    events: list[tuple[float, str]] = field(default_factory=list)
    n_segments: int = 0
    n_rhs: int = 0
    segments: list = field(default_factory=list)  # (start time, clutch modes, rhs evaluations) per segment
    j_: np.ndarray | None = None  # jerk da/dt of every body (see Model._jerk), computed on first use
    _jerk_of: Any = field(default=None, repr=False, compare=False)  # () -> j_

    def _b(self, name: str) -> int:
        try:
            return self.body_names.index(name)
        except ValueError:
            raise KeyError(f"no body {name!r}; bodies: {self.body_names}") from None

    def w(self, name: str) -> np.ndarray:
        """Angular speed of a body (rad/s)."""
        return self.w_[self._b(name)]

    def phi(self, name: str) -> np.ndarray:
        """Angle of a body (rad)."""
        return self.phi_[self._b(name)]

    def a(self, name: str) -> np.ndarray:
        """Angular acceleration of a body (rad/s^2)."""
        return self.a_[self._b(name)]

    def jerk(self, name: str) -> np.ndarray:
        """Jerk (rate of change of the angular acceleration) of a body (rad/s^3).

        Inside a segment the right-hand limit; at a segment's last point (an event) the left-hand limit,
        so the jump at a backlash contact or a clutch lock-up shows between the two points at that time.
        """
        if self.j_ is None and self._jerk_of is not None:
            self.j_ = self._jerk_of()  # one more pass over the equations: only for who asks
        return self.j_[self._b(name)]

    def tau(self, name: str) -> np.ndarray:
        """Torque of a part: ``tau`` of two-flange parts (flange_b.tau), the source torque of a source."""
        return self.tau_[name]

    def w_rel(self, name: str) -> np.ndarray:
        return self.w_rel_[name]

    def phi_rel(self, name: str) -> np.ndarray:
        return self.phi_rel_[name]

    def mode(self, name: str) -> np.ndarray:
        """Clutch: -1 backward, 0 stuck, 1 forward, 2 free. Backlash: -1, 0 (in the gap), +1 contact side."""
        return self.mode_[name]

    def energy(self, name: str) -> np.ndarray:
        """Dissipated energy of a part (J), or the work done by a source (J), from t[0]."""
        return self.energy_[name]

    def energy_balance(self) -> dict[str, float]:
        """Work of sources against kinetic + elastic energy + all dissipation, at the end time."""
        src = sum(v[-1] for k, v in self.energy_.items() if k in self._sources)
        diss = sum(v[-1] for k, v in self.energy_.items() if k not in self._sources)
        dke = self.kinetic[-1] - self.kinetic[0]
        dpe = self.potential[-1] - self.potential[0]
        err = src - dke - dpe - diss
        scale = max(abs(src), abs(dke) + abs(dpe) + abs(diss), 1e-12)
        return {"source_work": src, "kinetic": dke, "elastic": dpe, "dissipated": diss,
                "error": err, "relative_error": abs(err) / scale}

    _sources: tuple[str, ...] = ()


class Model:
    """A set of bodies, two-flange parts and sources; ``simulate`` integrates it.

    ``components`` may list :class:`Inertia`, :class:`Fixed`, :class:`IdealGear`,
    :class:`SpringDamper`, :class:`ElastoBacklash`, :class:`Clutch`, :class:`Torque` and
    :class:`SpeedDependentTorque` objects in any order; bodies referenced by parts are added
    automatically. Names must be unique.
    """

    def __init__(self, components: Sequence[Any]):
        bodies: list[Inertia] = []
        # Every Fixed flange is tied to the world: kinematically they are one ground node (w = 0,
        # any torque), but each keeps its own angle phi0, which sets the start twist of the parts
        # fixed to it (see initial_state). Kept in order of first appearance.
        self.fixed: list[Fixed] = []
        self.gears: list[IdealGear] = []
        self.compliant: list[SpringDamper | ElastoBacklash] = []
        self.clutches: list[Clutch] = []
        self.sources: list[Torque | SpeedDependentTorque] = []
        self.diffs: list[Differential] = []
        for comp in components:
            if isinstance(comp, Inertia):
                bodies.append(comp)
            elif isinstance(comp, Fixed):
                if comp not in self.fixed:
                    self.fixed.append(comp)
            elif isinstance(comp, IdealGear):
                self.gears.append(comp)
            elif isinstance(comp, (SpringDamper, ElastoBacklash)):
                self.compliant.append(comp)
            elif isinstance(comp, Clutch):
                self.clutches.append(comp)
            elif isinstance(comp, (Torque, SpeedDependentTorque)):
                self.sources.append(comp)
            elif isinstance(comp, Differential):
                self.diffs.append(comp)
            else:
                raise ModelError(f"unknown component {comp!r}")
        for part in [*self.gears, *self.compliant, *self.clutches]:
            for body in (part.a, part.b):
                if isinstance(body, Fixed):
                    if body not in self.fixed:
                        self.fixed.append(body)
                elif body not in bodies:
                    bodies.append(body)
        for d in self.diffs:
            for body in (d.carrier, d.left, d.right):
                if isinstance(body, Fixed):
                    if body not in self.fixed:
                        self.fixed.append(body)
                elif body not in bodies:
                    bodies.append(body)
        for s in self.sources:
            if isinstance(s.body, Fixed):
                raise ModelError(f"source {s.name!r} acts on the fixed flange")
            if s.body not in bodies:
                bodies.append(s.body)
        self.bodies = bodies
        names = [b.name for b in bodies] + [p.name for p in [*self.gears, *self.compliant, *self.clutches,
                                                              *self.sources, *self.diffs]]
        if len(set(names)) != len(names):
            raise ModelError(f"component names must be unique: {names}")
        # internal body list: inertias, then one ground node if any Fixed flange is used
        grounded = bool(self.fixed)
        self.n = n = len(bodies) + (1 if grounded else 0)
        self.ig = len(bodies) if grounded else -1
        J = np.array([b.J for b in bodies] + ([0.0] if grounded else []))
        self.J0 = J
        self._index = {id(b): i for i, b in enumerate(bodies)}

        def idx(body):
            return self.ig if isinstance(body, Fixed) else self._index[id(body)]

        self._idx = idx
        m, nc = len(self.compliant), len(self.clutches)
        self.ia_sp = np.array([idx(p.a) for p in self.compliant], dtype=int)
        self.ib_sp = np.array([idx(p.b) for p in self.compliant], dtype=int)
        self.c_sp = np.array([p.c for p in self.compliant], dtype=float).reshape(-1, 1)
        self.d_sp = np.array([p.d for p in self.compliant], dtype=float).reshape(-1, 1)
        self.phi0_sp = np.array([p.phi_rel0 for p in self.compliant], dtype=float).reshape(-1, 1)
        bh = [p.backlash / 2 if isinstance(p, ElastoBacklash) and p.backlash > BACKLASH_EPS else 0.0
              for p in self.compliant]
        self.bh_sp = np.array(bh, dtype=float).reshape(-1, 1)
        self.is_bl = self.bh_sp[:, 0] > 0
        self.any_bl = bool(self.is_bl.any())
        self.ia_cl = np.array([idx(p.a) for p in self.clutches], dtype=int)
        self.ib_cl = np.array([idx(p.b) for p in self.clutches], dtype=int)
        self.K_sp = np.zeros((n, m))
        for e in range(m):
            self.K_sp[self.ia_sp[e], e] += 1.0
            self.K_sp[self.ib_sp[e], e] -= 1.0
        self.K_cl = np.zeros((n, nc))
        for e in range(nc):
            self.K_cl[self.ia_cl[e], e] += 1.0
            self.K_cl[self.ib_cl[e], e] -= 1.0
        self.src_body = [idx(s.body) for s in self.sources]
        # state layout: what the right-hand side reads (speeds, relative angles) comes first, so the
        # integrator forms stage states only for those (see _rk45.integrate, n_read)
        self.sl_w = slice(0, n)
        self.sl_tw = slice(n, n + m)
        self.sl_phi = slice(n + m, 2 * n + m)
        self.n_read = n + m
        self.sl_esp = slice(2 * n + m, 2 * n + 2 * m)
        self.sl_ecl = slice(2 * n + 2 * m, 2 * n + 2 * m + nc)
        self.sl_src = slice(2 * n + 2 * m + nc, 2 * n + 2 * m + nc + len(self.sources))
        self.nx = 2 * n + 2 * m + nc + len(self.sources)
        self._modes: dict[tuple[int, ...], _Mode] = {}
        self._rhs: dict[tuple[int, ...], tuple] = {}  # generated right-hand sides per mode (see _make_rhs)
        bps: set[float] = set()
        for c in self.clutches:
            bps.update(c.f_normalized.breakpoints)
        for s in self.sources:
            bps.update(s.breakpoints)
        self.breakpoints = np.array(sorted(bps), dtype=float)

    # ---------------------------------------------------------------------------------------
    # modes
    # ---------------------------------------------------------------------------------------

    def _compile(self, key: tuple[int, ...]) -> _Mode:
        mode = self._modes.get(key)
        if mode is not None:
            return mode
        n = self.n
        adj: list[list[tuple[int, str, int, float]]] = [[] for _ in range(n)]
        for g, gear in enumerate(self.gears):  # w_a = ratio * w_b
            a, b = self._idx(gear.a), self._idx(gear.b)
            adj[a].append((b, "gear", g, 1.0 / gear.ratio))
            adj[b].append((a, "gear", g, gear.ratio))
        stuck = [j for j, k in enumerate(key) if k == STUCK]
        for j in stuck:
            a, b = self.ia_cl[j], self.ib_cl[j]
            adj[a].append((b, "clutch", j, 1.0))
            adj[b].append((a, "clutch", j, 1.0))
        r = np.zeros(n)
        seen = np.zeros(n, dtype=bool)
        M = np.zeros((n, n))
        N_stuck = np.zeros((len(stuck), n))
        N_gear = np.zeros((len(self.gears), n))
        groups, group_J, grounded = [], [], []
        order = ([self.ig] if self.ig >= 0 else []) + [i for i in range(n) if i != self.ig]
        for root in order:
            if seen[root]:
                continue
            seen[root] = True
            r[root] = 1.0
            members, parent = [root], {root: None}
            queue = [root]
            while queue:
                p = queue.pop(0)
                for q, kind, e, factor in adj[p]:
                    if parent[p] is not None and parent[p][1:] == (kind, e):
                        continue
                    if seen[q]:
                        if kind == "clutch" and abs(r[q] - r[p] * factor) <= 1e-12 * abs(r[q]):
                            # a stuck clutch in parallel with another rigid path (two brakes on one body,
                            # clutches in a ring): kinematically redundant, so the torque split is not
                            # determined; this one carries none and the other path all (it stays stuck
                            # until that path breaks away; then it is the path and carries the load)
                            continue
                        names = self._names([p, q])
                        raise ModelError(f"rigid loop through {kind} between {names}: parts in parallel "
                                         "with a gear or a stuck clutch are not supported")
                    seen[q] = True
                    r[q] = r[p] * factor
                    parent[q] = (p, kind, e)
                    members.append(q)
                    queue.append(q)
            is_ground = root == self.ig
            Jg = float(sum(r[k] ** 2 * self.J0[k] for k in members))
            if not is_ground and Jg <= 0.0 and not self.diffs:
                raise ModelError(f"bodies {self._names(members)} have no inertia and are not tied "
                                 "rigidly to one (put an Inertia there)")
            if not is_ground and Jg > 0.0:
                for k in members:
                    for j in members:
                        M[k, j] = r[k] * r[j] / Jg
            # constraint torques: cut the tree at each edge
            children: dict[int, list[int]] = {k: [] for k in members}
            for k in members[1:]:
                children[parent[k][0]].append(k)
            for q in members[1:]:
                p, kind, e = parent[q]
                sub, stack = [], [q]
                while stack:
                    k = stack.pop()
                    sub.append(k)
                    stack.extend(children[k])
                if kind == "clutch":
                    s = -1.0 if q == self.ib_cl[e] else 1.0
                    N_stuck[stuck.index(e), sub] = s * r[sub] / r[q]
                else:
                    gear = self.gears[e]
                    s = -1.0 if q == self._idx(gear.b) else gear.ratio
                    N_gear[e, sub] = s * r[sub] / r[q]
            groups.append(members)
            group_J.append(Jg)
            grounded.append(is_ground)
        general = self._differential_groups(groups, r, group_J, grounded, M, N_stuck, N_gear) if self.diffs else []
        sliding = [j for j, k in enumerate(key) if k in (FORWARD, BACKWARD)]
        group_of = {k: g for g, members in enumerate(groups) for k in members}
        held = frozenset(j for j in sliding if group_of[self.ia_cl[j]] == group_of[self.ib_cl[j]])
        mode = _Mode(key=key, M=M, sliding=sliding, slide_sign=np.array([float(key[j]) for j in sliding]),
                     held=held,
                     stuck=stuck, N_stuck=N_stuck, N_gear=N_gear, groups=groups, ratios=r.copy(),
                     group_J=group_J, grounded=grounded, general=general)
        self._modes[key] = mode
        return mode

    def _differential_groups(self, groups, r, group_J, grounded, M, N_stuck, N_gear) -> list[tuple]:
        """Rigid groups joined by differentials, as groups with several degrees of freedom (fills M,
        corrects N_stuck and N_gear in place; returns (members, projection, group indices) of each).

        Each rigid group g moves with one coordinate q_g (w_k = r_k q_g; a grounded group has none), so
        the speeds of the joined groups are w = B q. A differential asks 2 w_c = w_l + w_r: rows C q = 0,
        whence q = N z and w = P z with P = B N. Then a = P (P^T J P)^-1 P^T T (the constrained Newton
        equations), and the differential's own torque lambda follows from each rigid group's balance,
        C^T lambda = B^T (J a - T): it acts on the bodies as D^T lambda (D the rows 2 e_c - e_l - e_r),
        which the constraint torques of the stuck clutches and gears inside the groups must include.
        """
        n = self.n
        group_of = {k: g for g, members in enumerate(groups) for k in members}
        joined = list(range(len(groups)))

        def root(g):
            while joined[g] != g:
                g = joined[g]
            return g

        for d in self.diffs:
            ids = [group_of[self._idx(b)] for b in (d.carrier, d.left, d.right)]
            for g in ids[1:]:
                joined[root(g)] = root(ids[0])
        out = []
        correction = np.eye(n)
        for top in sorted({root(g) for g in range(len(groups))}):
            gs = [g for g in range(len(groups)) if root(g) == top]
            ds = [d for d in self.diffs if root(group_of[self._idx(d.carrier)]) == top]
            if not ds:
                if any(group_J[g] <= 0.0 and not grounded[g] for g in gs):
                    g = next(g for g in gs if group_J[g] <= 0.0 and not grounded[g])
                    raise ModelError(f"bodies {self._names(groups[g])} have no inertia and are not tied "
                                     "rigidly to one (put an Inertia there)")
                continue
            members = [k for g in gs for k in groups[g]]
            free = [g for g in gs if not grounded[g]]
            B = np.zeros((n, len(free)))
            for col, g in enumerate(free):
                for k in groups[g]:
                    B[k, col] = r[k]
            D = np.zeros((len(ds), n))
            for i, d in enumerate(ds):
                D[i, self._idx(d.carrier)] += 2.0
                D[i, self._idx(d.left)] -= 1.0
                D[i, self._idx(d.right)] -= 1.0
            C = D @ B
            from scipy.linalg import null_space  # only models with a differential need it

            Nz = null_space(C) if C.size else np.eye(len(free))
            P = B @ Nz
            JP = P.T @ (self.J0[:, None] * P)
            if P.shape[1] and np.linalg.cond(JP) > 1e12:
                raise ModelError(f"bodies {self._names(members)} joined by a differential have no inertia "
                                 "in some direction of motion (put an Inertia on each output)")
            Msub = P @ np.linalg.solve(JP, P.T) if P.shape[1] else np.zeros((n, n))
            for k in members:
                for j in members:
                    M[k, j] = Msub[k, j]
            L = np.linalg.pinv(C.T) @ B.T  # lambda = L (J a - T)
            correction -= D.T @ L
            Pi = (Msub * self.J0[None, :])[np.ix_(members, members)]  # w <- P (P^T J P)^-1 P^T J w
            out.append((members, Pi, gs))
        if out:
            N_stuck[:] = N_stuck @ correction
            N_gear[:] = N_gear @ correction
        return out

    def _names(self, idxs) -> list[str]:
        return [self.bodies[i].name if i != self.ig else "fixed" for i in idxs]

    # ---------------------------------------------------------------------------------------
    # the right-hand side (flat arrays; X has one column per time point)
    # ---------------------------------------------------------------------------------------

    def _eval(self, t: np.ndarray, X: np.ndarray, mode: _Mode, full: bool = False):
        n = self.n
        w = X[:n]
        k = X.shape[1]
        tw = X[self.sl_tw]
        wrel_sp = w[self.ib_sp] - w[self.ia_sp]
        dphi = tw - self.phi0_sp
        tau_c = self.c_sp * (dphi - np.clip(dphi, -self.bh_sp, self.bh_sp))
        tau_d = self.d_sp * wrel_sp
        tau_sp = tau_c + tau_d
        if self.any_bl:
            s = tau_sp
            plus = np.where(s <= 0.0, 0.0, tau_c + np.minimum(tau_c, tau_d))
            minus = np.where(s >= 0.0, 0.0, tau_c + np.maximum(tau_c, tau_d))
            bh = self.bh_sp
            tb = np.where(dphi > bh, plus, np.where(dphi < -bh, minus, 0.0))
            tau_sp = np.where(self.is_bl[:, None], tb, tau_sp)
        T = self.K_sp @ tau_sp
        tau_cl = np.zeros((len(self.clutches), k))
        wrel_cl = w[self.ib_cl] - w[self.ia_cl]
        for i, j in enumerate(mode.sliding):
            c = self.clutches[j]
            sgn = mode.slide_sign[i]
            tau_cl[j] = sgn * c.mu_of(wrel_cl[j]) * c.cgeo * c.fn_max * np.clip(c.f_normalized(t), 0.0, None)
        if mode.sliding:
            T = T + self.K_cl @ tau_cl
        tau_src = np.empty((len(self.sources), k))
        for i, s in enumerate(self.sources):
            tau_src[i] = s.torque(t, w[self.src_body[i]])
            T[self.src_body[i]] += tau_src[i]
        a = mode.M @ T
        p_sp = (tau_sp - tau_c) * wrel_sp
        p_cl = tau_cl * wrel_cl
        p_src = tau_src * w[self.src_body] if self.sources else tau_src
        dx = np.concatenate([a, wrel_sp, w, p_sp, p_cl, p_src], axis=0)
        if not full:
            return dx
        resid = self.J0[:, None] * a - T
        if mode.stuck:
            tau_cl[mode.stuck] = mode.N_stuck @ resid
        tau_gear = mode.N_gear @ resid
        return dx, dict(a=a, tau_sp=tau_sp, tau_c=tau_c, dphi=dphi, wrel_sp=wrel_sp, tau_cl=tau_cl,
                        wrel_cl=wrel_cl, tau_src=tau_src, tau_gear=tau_gear)

    def _make_rhs(self, mode: _Mode):
        """The right-hand side ``f(t, x)`` of one mode on plain floats (the integrator's hot path).

        Same equations as :meth:`_eval` (which the outputs use, vectorised over time). Why it is
        generated code: ``f`` runs about six times per integration step and a driveline state has
        about a dozen entries, so the cost is Python overhead (loops over parts, tuple unpacking,
        list building), not arithmetic. :meth:`_rhs_source` writes the mode's equations out as one
        straight-line function of scalars -- what a Modelica tool does -- with every parameter that
        is constant in the mode inlined; the terms are summed in the same order as before, so the
        floating-point results are unchanged. The text is kept on ``f.source`` for inspection.

        Returns ``f`` (array in, array out, for ``solve_ivp``; ``f.on_lists`` takes and returns
        lists, for :mod:`models.rotational._rk45`) and ``forces(t, xs) -> (T, a)`` (body torques and
        accelerations, used by the stuck-clutch breakaway events).
        """
        cached = self._rhs.get(mode.key)
        if cached is not None:
            return cached
        source, namespace = self._rhs_source(mode)
        code = _RHS_CODE.get(source)
        if code is None:
            if len(_RHS_CODE) > 256:  # bounded: structures, not parameter values, are the keys
                _RHS_CODE.clear()
            code = _RHS_CODE[source] = compile(source, "<models.rotational generated rhs>", "exec")
        exec(code, namespace)  # noqa: S102 - our own text, built from the model structure only
        f_lists, forces = namespace["rhs"], namespace["forces"]

        def f(t, x):
            return np.array(f_lists(t, x.tolist()))

        f.on_lists = f_lists
        f.source = source
        self._rhs[mode.key] = f, forces
        return f, forces

    def _rhs_source(self, mode: _Mode) -> tuple[str, dict]:
        """Python source of ``rhs(t, x) -> dx`` and ``forces(t, x) -> (T, a)`` for one mode (see _make_rhs).

        The text names the parameters (``c0``, ``J1``, ...) and the namespace holds their values and
        the signal functions, so the text depends only on the model's structure and its compiled
        code is shared by every model of that structure (compiling takes ~2 ms, a sizeable part of a run).
        State layout as in :class:`Model`: ``x[i]`` speeds, ``x[n+e]`` relative angles. No text from
        the user (part names) enters the source: only indices, fixed words and parameter names.
        """
        n, nc = self.n, len(self.clutches)
        ns: dict[str, Any] = {}
        body: list[str] = []
        terms: list[list[str]] = [[] for _ in range(n)]  # torque terms on each body, in summation order
        dtw, p_sp, p_cl, p_src = [], [], ["0.0"] * nc, []
        for e, part in enumerate(self.compliant):
            ia, ib, ix = int(self.ia_sp[e]), int(self.ib_sp[e]), self.sl_tw.start + e
            bh = float(self.bh_sp[e, 0])
            ns.update({f"c{e}": float(self.c_sp[e, 0]), f"d{e}": float(self.d_sp[e, 0]),
                       f"phi0_{e}": float(self.phi0_sp[e, 0]), f"bh{e}": bh, f"nbh{e}": -bh})
            tc, ts, wr = f"tau_c{e}", f"tau_s{e}", f"wr_s{e}"
            kind = "ElastoBacklash" if isinstance(part, ElastoBacklash) else "SpringDamper"
            body += [f"# compliant part {e} ({kind}), body {ia} -> body {ib}",
                     f"{wr} = x[{ib}] - x[{ia}]", f"dphi = x[{ix}] - phi0_{e}", f"tau_d = d{e} * {wr}"]
            if bh <= 0.0:
                body += [f"{tc} = c{e} * dphi", f"{ts} = {tc} + tau_d"]
            else:  # the contact pushes only; |tau_d| <= |tau_c| (min/max written out as Python's do)
                body += [f"if dphi > bh{e}:",
                         f"    {tc} = c{e} * (dphi - bh{e})",
                         f"    {ts} = 0.0 if {tc} + tau_d <= 0.0 else {tc} + (tau_d if tau_d < {tc} else {tc})",
                         f"elif dphi < nbh{e}:",
                         f"    {tc} = c{e} * (dphi + bh{e})",
                         f"    {ts} = 0.0 if {tc} + tau_d >= 0.0 else {tc} + (tau_d if tau_d > {tc} else {tc})",
                         "else:",
                         f"    {tc} = {ts} = 0.0"]
            terms[ia].append(f"+ {ts}")
            terms[ib].append(f"- {ts}")
            dtw.append(wr)
            p_sp.append(f"({ts} - {tc}) * {wr}")
        for j in mode.sliding:
            cl = self.clutches[j]
            ia, ib = int(self.ia_cl[j]), int(self.ib_cl[j])
            tk, wr = f"tau_k{j}", f"wr_k{j}"
            ns[f"f_at{j}"] = cl.f_normalized.at
            body += [f"# clutch {j}: sliding {MODE_NAMES[mode.key[j]]}, body {ia} -> body {ib}",
                     f"{wr} = x[{ib}] - x[{ia}]", f"f = f_at{j}(t)", "if not f > 0.0:", "    f = 0.0"]
            sgn, k = float(mode.key[j]), cl.cgeo * cl.fn_max
            if cl.mu_table.shape[0] == 1:  # tau = sign*mu0*cgeo*fn_max*f, the constant factor folded
                ns[f"k{j}"] = (sgn * float(cl.mu0)) * k
                body.append(f"{tk} = k{j} * f")
            else:
                ns.update({f"mu_at{j}": cl.mu_at, f"sgn{j}": sgn, f"k{j}": k})
                body.append(f"{tk} = sgn{j} * mu_at{j}({wr}) * k{j} * f")
            terms[ia].append(f"+ {tk}")
            terms[ib].append(f"- {tk}")
            p_cl[j] = f"{tk} * {wr}"
        for i, s in enumerate(self.sources):
            k, tq = self.src_body[i], f"tau_q{i}"
            if isinstance(s, Torque) and isinstance(s.signal, Constant):
                ns[f"M{i}"] = float(s.signal.k)
                body.append(f"{tq} = M{i}  # source {i}: constant torque on body {k}")
            else:
                ns[f"torque_at{i}"] = s.torque_at
                body.append(f"{tq} = torque_at{i}(t, x[{k}])  # source {i} on body {k}")
            terms[k].append(f"+ {tq}")
            p_src.append(f"{tq} * x[{k}]")
        body.append("# body torques, and accelerations (a rigid group shares one: a_k = r_k sum_j r_j T_j / J_g)")
        for k in range(n):
            body.append(f"T{k} = " + (f"0.0 {' '.join(terms[k])}" if terms[k] else "0.0"))
        acc = ["0.0"] * n  # grounded groups do not move
        merged = {g for _, _, gs in mode.general for g in gs}
        for members, _, _ in mode.general:  # joined by a differential: a = M T on the members
            for k in members:
                row = [(j, float(mode.M[k, j])) for j in members if mode.M[k, j] != 0.0]
                for j, v in row:
                    ns[f"m{k}_{j}"] = v
                acc[k] = "(0.0 " + " ".join(f"+ m{k}_{j} * T{j}" for j, _ in row) + ")"
        for g, (members, g_J, gnd) in enumerate(zip(mode.groups, mode.group_J, mode.grounded)):
            if gnd or g in merged:
                continue
            ns[f"J{g}"] = g_J
            if len(members) == 1:
                acc[members[0]] = f"T{members[0]} / J{g}"
                continue
            for k in members:
                ns[f"r{k}"] = float(mode.ratios[k])
            body.append(f"q{g} = (0.0 " + " ".join(f"+ r{k} * T{k}" for k in members) + f") / J{g}")
            for k in members:
                acc[k] = f"r{k} * q{g}"
        body += [f"a{k} = {acc[k]}" for k in range(n)]
        dx = [f"a{k}" for k in range(n)] + dtw + [f"x[{k}]" for k in range(n)] + p_sp + p_cl + p_src
        text = "\n".join("    " + line for line in body)
        source = (f"def rhs(t, x):\n{text}\n    return [{', '.join(dx)}]\n\n\n"
                  f"def forces(t, x):\n{text}\n    return [{', '.join(f'T{k}' for k in range(n))}], "
                  f"[{', '.join(f'a{k}' for k in range(n))}]\n")
        return source, ns

    def _stuck_torques(self, t: float, x: np.ndarray, mode: _Mode) -> np.ndarray:
        _, out = self._eval(np.array([t]), x.reshape(-1, 1), mode, full=True)
        return out["tau_cl"][mode.stuck, 0]

    def _tau0_max(self, j: int, t: float) -> float:
        c = self.clutches[j]
        return float(c.peak * c.capacity(np.array([t]))[0])

    def _fnorm(self, j: int, t: float) -> float:
        return self.clutches[j].f_normalized.at(t)

    # ---------------------------------------------------------------------------------------
    # mode switching at a (re)start
    # ---------------------------------------------------------------------------------------

    def _settle(self, t: float, x: np.ndarray, key: list[int] | None, fired: tuple[str, int] | None):
        w = x[self.sl_w]
        wscale = 1e-9 * (1.0 + float(np.max(np.abs(w))) if w.size else 1.0)
        new = []
        for j in range(len(self.clutches)):
            prev = None if key is None else key[j]
            wr = w[self.ib_cl[j]] - w[self.ia_cl[j]]
            free = self._fnorm(j, t) <= F_EPS
            if fired == ("engage", j) or fired == ("release", j):  # the event decides (no re-test at the root)
                free = fired[0] == "release"
            if free:
                new.append(FREE)
            elif prev == STUCK:
                new.append(STUCK)
            elif prev in (FORWARD, BACKWARD):
                crossed = fired == ("slip", j) or np.sign(wr) == -prev or abs(wr) <= wscale
                new.append(STUCK if crossed else prev)
            else:  # start or Free -> engaged: direction from the sign of w_rel
                new.append(STUCK if abs(wr) <= wscale else (FORWARD if wr > 0 else BACKWARD))
        for j in range(len(self.clutches)):  # a clutch held beside a stuck path stays as it slid (mode.held)
            prev = None if key is None else key[j]
            if prev in (FORWARD, BACKWARD) and new[j] == STUCK and fired != ("slip", j):
                trial = tuple(prev if i == j else k for i, k in enumerate(new))
                if j in self._compile(trial).held:
                    new[j] = prev
        if fired is not None and fired[0] == "breakaway":
            j = fired[1]
            mode = self._compile(tuple(new))
            tau = self._stuck_torques(t, x, mode)[mode.stuck.index(j)]
            new[j] = FORWARD if tau > 0 else BACKWARD
        for _ in range(len(self.clutches) + 1):  # release clutches that cannot hold
            mode = self._compile(tuple(new))
            if not mode.stuck:
                break
            tau = self._stuck_torques(t, x, mode)
            lim = np.array([self._tau0_max(j, t) for j in mode.stuck])
            excess = np.abs(tau) - lim * (1.0 + 1e-12)
            if np.all(excess <= 0.0):
                break
            i = int(np.argmax(excess / np.maximum(lim, 1e-300)))
            new[mode.stuck[i]] = FORWARD if tau[i] > 0 else BACKWARD
        mode = self._compile(tuple(new))
        # momentum-conserving common speed of each rigid group (removes drift and O(tol) w_rel)
        x = x.copy()
        merged = {g for _, _, gs in mode.general for g in gs}
        for members, Pi, _ in mode.general:
            x[members] = Pi @ x[members]
        for g, (members, Jg, gnd) in enumerate(zip(mode.groups, mode.group_J, mode.grounded)):
            if (len(members) == 1 and not gnd) or g in merged:
                continue
            r = mode.ratios[members]
            wg = 0.0 if gnd else float(np.sum(r * self.J0[members] * x[members]) / Jg)
            x[members] = r * wg
        # backlash sides: which gap edge events are watched
        sides = []
        tw = x[self.sl_tw]
        wr = x[self.sl_w][self.ib_sp] - x[self.sl_w][self.ia_sp]
        for e in range(len(self.compliant)):
            bh = self.bh_sp[e, 0]
            if bh <= 0:
                sides.append(0)
                continue
            dphi = tw[e] - self.phi0_sp[e, 0]
            tol = 1e-9 * bh
            if dphi > bh + tol or (abs(dphi - bh) <= tol and wr[e] > 0):
                sides.append(1)
            elif dphi < -bh - tol or (abs(dphi + bh) <= tol and wr[e] < 0):
                sides.append(-1)
            else:
                sides.append(0)
        return new, sides, x

    def _events(self, mode: _Mode, sides: list[int], forces, x: np.ndarray | None = None):
        events, tags = [], []

        def add(fn, direction, tag):
            fn.terminal = True
            fn.direction = direction
            events.append(fn)
            tags.append(tag)

        J0 = self.J0.tolist()
        for i, j in enumerate(mode.sliding):
            if j in mode.held:  # w_rel = 0 throughout: no slip to watch
                continue
            ia, ib = self.ia_cl[j], self.ib_cl[j]
            add(lambda t, x, ia=ia, ib=ib: x[ib] - x[ia], -mode.slide_sign[i], ("slip", j))
        for i, j in enumerate(mode.stuck):
            row = [(k, float(v)) for k, v in enumerate(mode.N_stuck[i]) if v != 0.0]
            clutch = self.clutches[j]
            k_max = clutch.peak * clutch.mu0 * clutch.cgeo * clutch.fn_max

            def brk(t, x, row=row, clutch=clutch, k_max=k_max):
                T, a = forces(t, x)
                tau = sum(v * (J0[k] * a[k] - T[k]) for k, v in row)
                f = clutch.f_normalized.at(t)
                return abs(tau) - k_max * (f if f > 0.0 else 0.0)
            add(brk, 1.0, ("breakaway", j))
        for j, k in enumerate(mode.key):
            c = self.clutches[j]
            add(lambda t, x, c=c: c.f_normalized.at(t) - F_EPS, 1.0 if k == FREE else -1.0,
                ("engage" if k == FREE else "release", j))
        for e, side in enumerate(sides):
            bh = self.bh_sp[e, 0]
            if bh <= 0:
                continue
            ix = self.sl_tw.start + e
            off = self.phi0_sp[e, 0]
            # A segment that starts on an edge (e.g. a driveline at rest with the lash against a flank)
            # would see g = 0 at both ends of every step while nothing moves, which the sign test counts
            # as an event, again and again. Such an edge is watched 2*tol beyond the start point, in the
            # direction it must be crossed (tol as in _settle, 1e-9*b/2): the same side after the crossing.
            tol2 = 2e-9 * bh
            dphi = None if x is None else float(x[ix]) - off
            hi, lo = bh, -bh
            if dphi is not None and abs(dphi - bh) <= tol2 / 2:
                hi = bh - tol2 if side == 1 else bh + tol2
            if dphi is not None and abs(dphi + bh) <= tol2 / 2:
                lo = -bh + tol2 if side == -1 else -bh - tol2
            if side >= 0:
                add(lambda t, x, ix=ix, off=off, hi=hi: x[ix] - off - hi, -1.0 if side == 1 else 1.0, ("gap+", e))
            if side <= 0:
                add(lambda t, x, ix=ix, off=off, lo=lo: x[ix] - off - lo, 1.0 if side == -1 else -1.0, ("gap-", e))
        return events, tags

    # ---------------------------------------------------------------------------------------
    # simulate
    # ---------------------------------------------------------------------------------------

    def initial_state(self) -> np.ndarray:
        x = np.zeros(self.nx)
        phi = x[self.sl_phi]  # a view; the ground node's entry stays 0 (it never moves)
        for i, b in enumerate(self.bodies):
            x[i] = b.w
            phi[i] = b.phi

        def start_angle(body) -> float:  # a Fixed flange sits at its own phi0, not the ground node's
            return float(body.phi0) if isinstance(body, Fixed) else float(body.phi)

        for e, p in enumerate(self.compliant):
            x[self.sl_tw.start + e] = start_angle(p.b) - start_angle(p.a)
        return x

    def simulate(self, t_end: float, t_start: float = 0.0, dt_out: float = 1e-3, rtol: float = 1e-6,
                 atol: float = 1e-6, max_step: float = np.inf, method: str = "RK45",
                 max_segments: int = 10000) -> Result:
        """Integrate from ``t_start`` to ``t_end``; outputs every ``dt_out`` plus every event time.

        ``atol`` applies to speeds, angles and energies; relative angles use ``atol*1e-2``.
        """
        if not t_end > t_start:
            raise ModelError("t_end must be > t_start")
        x = self.initial_state()
        key, sides, x = self._settle(t_start, x, None, None)
        atol_v = np.full(self.nx, atol)
        atol_v[self.sl_tw] = atol * 1e-2
        atol_list = atol_v.tolist()
        grid = np.arange(t_start, t_end, dt_out) if dt_out > 0 else np.array([t_start])
        bps = self.breakpoints[(self.breakpoints > t_start) & (self.breakpoints < t_end)]
        ts_out, xs_out, keys_out, sides_out = [], [], [], []
        events_log: list[tuple[float, str]] = []
        t = t_start
        nrhs = 0
        zero_run = 0
        nseg = 0
        seg_log: list[tuple[float, tuple[int, ...], int]] = []  # (start, clutch modes, rhs evaluations)
        while True:
            mode = self._compile(tuple(key))
            nxt = bps[bps > t + 1e-12 * max(1.0, abs(t))]
            te = float(nxt[0]) if nxt.size else t_end

            rhs, forces = self._make_rhs(mode)
            evs, tags = self._events(mode, sides, forces, x)

            if method == "RK45":
                # same algorithm as solve_ivp's RK45 without its per-step overhead (see _rk45)
                seg = _rk45.integrate(rhs.on_lists, t, te, x.tolist(), rtol, atol_list, max_step,
                                      evs, [ev.direction for ev in evs], n_read=self.n_read)
                status, nfev, message = seg.status, seg.nfev, seg.message
                fired = tags[seg.event] if seg.status == 1 else None
                t_new, x_new = float(seg.t[-1]), np.array(seg.y[-1])
                x_first, dense = np.array(seg.y[0]), lambda tt, seg=seg: _rk45.dense_states(seg, tt)
            else:
                sol = solve_ivp(rhs, (t, te), x, method=method, events=evs or None, dense_output=True,
                                rtol=rtol, atol=atol_v, max_step=max_step)
                status, nfev, message = sol.status, sol.nfev, sol.message
                fired = None
                if sol.status == 1:
                    fired = next(tags[k] for k, tev in enumerate(sol.t_events) if tev.size)
                t_new, x_new = float(sol.t[-1]), sol.y[:, -1]
                x_first, dense = sol.y[:, 0], lambda tt, sol=sol: self._dense_scipy(sol, tt)
            nseg += 1
            nrhs += nfev
            seg_log.append((t, mode.key, nfev))
            if status < 0:
                raise ModelError(f"integration failed at t={t}: {message}")
            # solver steps end at the event (or te); outputs on the grid from the solver's interpolant
            seg_t, seg_x = self._resample(t, t_new, x_first, x_new, grid, dense)
            ts_out.append(seg_t)
            xs_out.append(seg_x)
            keys_out.append(mode.key)
            sides_out.append(tuple(sides))
            zero_run = zero_run + 1 if t_new - t <= 1e-12 * max(1.0, abs(t)) else 0
            if zero_run > MAX_ZERO_SEGMENTS or nseg > max_segments:
                raise ModelError(f"too many events near t={t_new:.6g} s (chattering)")
            t, x = t_new, x_new
            if t >= t_end - 1e-12 * max(1.0, abs(t_end)):
                if fired is not None:
                    events_log.append((t, self._describe(fired, None, None)))
                break
            key, sides, x = self._settle(t, x, key, fired)
            if fired is not None:
                events_log.append((t, self._describe(fired, key, sides)))
        res = self._outputs(ts_out, xs_out, keys_out, sides_out, events_log, nseg, nrhs)
        res.segments = seg_log
        return res

    @staticmethod
    def _resample(t0: float, t1: float, x0: np.ndarray, x1: np.ndarray, grid: np.ndarray, dense):
        """States at the segment ends and at the output grid points inside the segment.

        ``dense(times)`` evaluates the solver's own interpolant (vectorised over ``times``).
        """
        inner = grid[(grid > t0 + 1e-12) & (grid < t1 - 1e-12)]
        ends = np.array([t0, t1])
        if inner.size == 0:
            return ends, np.stack([x0, x1], axis=1)
        return (np.concatenate([ends[:1], inner, ends[1:]]),
                np.concatenate([x0[:, None], dense(inner), x1[:, None]], axis=1))

    @staticmethod
    def _dense_scipy(sol, inner: np.ndarray) -> np.ndarray:
        """solve_ivp's dense output at ``inner``.

        For RK23 and RK45 (not DOP853) every step's interpolant is
        ``y_old + h*Q @ [x, x^2, ...]``; evaluating all of them in one vectorised pass avoids one
        Python call per step (that is what ``t_eval`` would cost).
        """
        interps = sol.sol.interpolants
        if not all(type(p).__name__ == "RkDenseOutput" for p in interps):
            return sol.sol(inner)
        Q = np.stack([p.Q for p in interps])  # (steps, nx, order+1)
        t_old = np.array([p.t_old for p in interps])
        h = np.array([p.h for p in interps])
        y_old = np.stack([p.y_old for p in interps])
        k = np.clip(np.searchsorted(sol.sol.ts, inner, side="right") - 1, 0, len(interps) - 1)
        xs = (inner - t_old[k]) / h[k]
        powers = np.cumprod(np.repeat(xs[:, None], Q.shape[2], axis=1), axis=1)
        y = y_old[k] + h[k, None] * np.einsum("knj,kj->kn", Q[k], powers)
        return y.T

    def _describe(self, fired: tuple[str, int], key, sides) -> str:
        """``"<part>: <event> -> <new mode>"``, e.g. ``"clutch: w_rel = 0 -> stuck"``."""
        kind, j = fired
        if kind in ("gap+", "gap-"):
            edge = "+b/2" if kind == "gap+" else "-b/2"
            after = "" if sides is None else " -> " + {1: "contact +", -1: "contact -", 0: "gap"}[sides[j]]
            return f"{self.compliant[j].name}: edge {edge}{after}"
        text = {"slip": "w_rel = 0", "breakaway": "breakaway", "engage": "engaged", "release": "released"}[kind]
        after = "" if key is None else " -> " + MODE_NAMES[key[j]]
        return f"{self.clutches[j].name}: {text}{after}"

    def _jerk(self, t: np.ndarray, X: np.ndarray, dX: np.ndarray, mode: _Mode) -> np.ndarray:
        """da/dt of every body along the trajectory of one segment (columns of ``X`` at times ``t``).

        A directional difference of the accelerations along the flow, ``(a(t + h, X + h dX) - a(t, X))/h``:
        the equations are piecewise (contact laws, min/max, clutch commands with kinks), so there is no
        closed derivative to write once; along the flow the difference is the one-sided derivative.
        Forward (right-hand limit) at every point but the segment's last, backward (left-hand limit)
        there, so each side of an event keeps its own value. Step ``h`` = 1e-7 s: truncation
        ~h*|d2a/dt2|, rounding ~eps*|a|/h, both far below the jerks of a driveline.
        """
        n = self.n
        h = 1e-7
        fwd = self._eval(t + h, X + h * dX, mode)[:n]
        j = (fwd - dX[:n]) / h
        if t.size > 1:
            back = self._eval(t[-1:] - h, X[:, -1:] - h * dX[:, -1:], mode)[:n]
            j[:, -1] = (dX[:n, -1] - back[:, 0]) / h
        return j

    def _outputs(self, ts, xs, keys, sides, events, nseg, nrhs) -> Result:
        m, nc = len(self.compliant), len(self.clutches)
        nb = len(self.bodies)
        tt, W, PHI, A, DX = [], [], [], [], []
        tau_sp, tw, wr_sp, tau_cl, wr_cl, tau_src, tau_g, mode_cl, mode_bl = ([] for _ in range(9))
        for t, X, key, side in zip(ts, xs, keys, sides):
            mode = self._compile(key)
            dX, out = self._eval(t, X, mode, full=True)
            DX.append(dX)
            tt.append(t)
            W.append(X[:nb])
            PHI.append(X[self.sl_phi][:nb])
            A.append(out["a"][:nb])
            tau_sp.append(out["tau_sp"])
            tw.append(X[self.sl_tw])
            wr_sp.append(out["wrel_sp"])
            tau_cl.append(out["tau_cl"])
            wr_cl.append(out["wrel_cl"])
            tau_src.append(out["tau_src"])
            tau_g.append(out["tau_gear"])
            mode_cl.append(np.repeat(np.array(key, dtype=float).reshape(-1, 1), t.size, axis=1))
            mode_bl.append(np.sign(np.where(np.abs(out["dphi"]) > self.bh_sp, out["dphi"], 0.0))
                           * self.is_bl[:, None])
        t = np.concatenate(tt)
        X = np.concatenate(xs, axis=1)
        cat = lambda lst, rows: np.concatenate(lst, axis=1) if rows else np.zeros((0, t.size))  # noqa: E731
        tau_sp, tw, wr_sp = cat(tau_sp, m), cat(tw, m), cat(wr_sp, m)
        tau_cl, wr_cl, mode_cl = cat(tau_cl, nc), cat(wr_cl, nc), cat(mode_cl, nc)
        tau_src, tau_g, mode_bl = cat(tau_src, len(self.sources)), cat(tau_g, len(self.gears)), cat(mode_bl, m)
        res = Result(t=t, body_names=[b.name for b in self.bodies], w_=np.concatenate(W, axis=1),
                     phi_=np.concatenate(PHI, axis=1), a_=np.concatenate(A, axis=1),
                     element_names=[p.name for p in [*self.gears, *self.compliant, *self.clutches, *self.sources]],
                     tau_={}, w_rel_={}, phi_rel_={}, mode_={}, energy_={},
                     kinetic=0.5 * np.sum(self.J0[:nb, None] * X[:nb] ** 2, axis=0),
                     potential=np.zeros(t.size), events=events, n_segments=nseg, n_rhs=nrhs)

        def jerk_of() -> np.ndarray:
            return np.concatenate([self._jerk(ti, Xi, dXi, self._compile(key))[:nb]
                                   for ti, Xi, dXi, key in zip(ts, xs, DX, keys)], axis=1)

        res._jerk_of = jerk_of
        for e, p in enumerate(self.compliant):
            res.tau_[p.name] = tau_sp[e]
            res.phi_rel_[p.name] = tw[e]
            res.w_rel_[p.name] = wr_sp[e]
            res.energy_[p.name] = X[self.sl_esp.start + e]
            dphi = tw[e] - self.phi0_sp[e, 0]
            bh = self.bh_sp[e, 0]
            res.potential = res.potential + 0.5 * p.c * (dphi - np.clip(dphi, -bh, bh)) ** 2
            if isinstance(p, ElastoBacklash):
                res.mode_[p.name] = mode_bl[e]
        for j, c in enumerate(self.clutches):
            res.tau_[c.name] = tau_cl[j]
            res.w_rel_[c.name] = wr_cl[j]
            res.mode_[c.name] = mode_cl[j]
            res.energy_[c.name] = X[self.sl_ecl.start + j]
        for i, s in enumerate(self.sources):
            res.tau_[s.name] = tau_src[i]
            res.energy_[s.name] = X[self.sl_src.start + i]
        for g, gear in enumerate(self.gears):
            res.tau_[gear.name] = tau_g[g]
        res._sources = tuple(s.name for s in self.sources)
        return res


def mode_name(value: float) -> str:
    return MODE_NAMES.get(int(round(value)), "unknown") if math.isfinite(value) else "unknown"
