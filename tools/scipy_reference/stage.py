#!/usr/bin/env python3
"""An independent Python implementation of the mudpen steering stage (docs/model.md §1-§7).

Written from the specification in docs/model.md, not from the Rust code, to cross-check mudpen and to
time the same model in scipy's ``solve_ivp``. It implements the reference closure:

- Rankine soil: σ(H) = γ H K_p + 2 C √K_p, K_p stated or tan²(45° + φ/2) (§2);
- the five resistances P1..P5 with the compaction laws scaled by r = σ/σ_ref (§2, §3);
- the drill-pipe torque M = k_MS g(α) r^nM S − k_Mθ θ, pipe laws ``path`` and ``lateral`` (§4);
- the translation along the plate and the moment balance with the capacities
  R_cap = P2 + P3 + P4 and T_cap = P1 L/2 + w (P2 h + P3 h/2 + P4 h/2) + P5 L/2, torque modes
  ``capacity`` and ``reaction`` (§5);
- the reduced 2×2 Newton-Euler system with the CG offsets (c1, c2) and the kinematics (§6);
- the passive stick/slip rules (§7): a stuck degree of freedom feels the reaction that keeps it
  at rest and starts sliding when |reaction| > capacity; a sliding one feels −sign(v)·capacity
  and sticks when its velocity reaches zero. Every switch is a terminal ``solve_ivp`` event; the
  integration restarts from the state at the event with the new modes. Layer boundaries are
  events too; a scheduled geology change ends a segment at its time.

Usage::

    python tools/scipy_reference/stage.py            # the V1-V5 table of docs/model.md §11
    python tools/scipy_reference/stage.py --bench    # timing and RHS counts (see README.md)

Only numpy and scipy are needed (requirements.txt). Nothing here is part of mudpen's build or CI.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Optional, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

SIGMA_REF_PA = 49_000.0  # §3: the paper-a soil at H = 1 m
STUCK = 0


# ---------------------------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Soil:
    """One soil (§2). ``kp`` is a stated K_p, or None for the Rankine value of Eq. 10."""

    cohesion_pa: float
    unit_weight_n_m3: float
    friction_angle_rad: float
    kp: Optional[float] = 1.0

    def passive_coefficient(self) -> float:
        if self.kp is None:
            return math.tan(math.pi / 4 + self.friction_angle_rad / 2) ** 2
        return self.kp


def preset(name: str) -> Soil:
    """The presets of §2: γ = 19 kN/m³ and K_p = 1 for all of them."""
    c, phi = {
        "paper-a": (15_000.0, 19.0),
        "soft": (2_000.0, 36.0),
        "middle": (50_000.0, 25.0),
        "hard": (100_000.0, 16.0),
    }[name]
    return Soil(c, 19_000.0, math.radians(phi), 1.0)


@dataclass(frozen=True)
class Constants:
    """docs/model.md §8's reference constants V1."""

    mass_kg: float = 36.0
    pitch_inertia_kg_m2: float = 900.0
    cg_x_m: float = 0.0
    cg_z_m: float = 0.0
    plate_length_m: float = 0.4
    blade_thickness_m: float = 0.01
    friction_coefficient: float = 0.1387
    k1: float = 0.0  # N/m³
    k2: float = 0.0  # N/m²
    k3: float = 27_700.0  # N/m
    n4: float = 0.0
    c1: float = 0.0  # N/rad
    c2: float = 50_000.0  # N/rad²
    n5: float = 0.5
    k_ms: float = 600.0  # N·m/m
    k_mtheta: float = 3000.0  # N·m/rad
    n_m: float = 0.5
    pipe_law: str = "path"  # or "lateral"
    torque_mode: str = "capacity"  # or "reaction"


Layers = tuple  # of (top_depth_m, Soil), the first at 0 m


@dataclass(frozen=True)
class Stage:
    """One steering stage: the IV.D baseline by default (§10)."""

    constants: Constants = field(default_factory=Constants)
    guiding_angle_rad: float = math.radians(30.0)
    propulsion_n: float = 3000.0
    area_m2: float = 0.025
    initial_depth_m: float = 1.0
    layers: Layers = ((0.0, preset("paper-a")),)
    changes: tuple = ()  # of (time_s, Layers): the whole seabed is replaced at time_s
    t_max_s: float = 10.0


# ---------------------------------------------------------------------------------------------
# The model: forces (§2-§5) and accelerations (§6-§7)
# ---------------------------------------------------------------------------------------------


class Model:
    """The stage's constants, precomputed; all methods are pure functions of (state, modes)."""

    def __init__(self, stage: Stage):
        c = stage.constants
        self.stage = stage
        self.c = c
        a = stage.guiding_angle_rad
        self.alpha = a
        self.cos_a, self.sin_a = math.cos(a), math.sin(a)
        self.F = stage.propulsion_n
        self.A = stage.area_m2
        self.L = c.plate_length_m
        self.h = c.blade_thickness_m
        self.B = self.A / self.L  # a change of area keeps L (§2)
        self.drive = self.F * self.cos_a  # F cos α
        self.g_pipe = 1.0 if c.pipe_law == "path" else self.sin_a / math.sin(math.radians(30.0))
        self.m = c.mass_kg
        self.Iy = c.pitch_inertia_kg_m2
        self.c1 = c.cg_z_m * self.cos_a - c.cg_x_m * self.sin_a
        self.c2 = c.cg_x_m * self.cos_a + c.cg_z_m * self.sin_a
        self.det = self.m * self.Iy - (self.m * self.c1) ** 2
        # per epoch: list of (top depth, soil coefficients)
        self.epochs = [self._layers(stage.layers)] + [self._layers(l) for _, l in stage.changes]

    def _layers(self, layers):
        out = []
        for top, soil in layers:
            kp = soil.passive_coefficient()
            out.append(
                (
                    top,
                    (
                        soil.unit_weight_n_m3,
                        kp,
                        2.0 * soil.cohesion_pa * math.sqrt(kp),
                        kp + 3.0 * math.tan(soil.friction_angle_rad),
                    ),
                )
            )
        return out

    def depth(self, y) -> float:
        return max(self.stage.initial_depth_m + y[1], 0.0)

    def layer_index(self, epoch: int, depth: float) -> int:
        idx = 0
        for i, (top, _) in enumerate(self.epochs[epoch]):
            if top <= depth:
                idx = i
        return idx

    def forces(self, y, epoch: int, layer: int):
        """P1..P5 (N), the pipe torque M (N·m) and σ at the state y (§2-§4)."""
        gamma, kp, coh, fric = self.epochs[epoch][layer][1]
        c = self.c
        H = self.depth(y)
        sigma = gamma * H * kp + coh
        r = sigma / SIGMA_REF_PA
        p1 = sigma * self.A
        p2 = c.friction_coefficient * self.A / self.cos_a**2 * (gamma * H * fric + coh)
        p3 = sigma * self.B * self.h
        s = max(y[2], 0.0)
        p4 = r**c.n4 * (c.k1 * s**3 + c.k2 * s**2 + c.k3 * s)
        th = abs(y[4])
        p5 = r**c.n5 * (c.c2 * th**2 + c.c1 * th)
        pipe = c.k_ms * self.g_pipe * r**c.n_m * y[2] - c.k_mtheta * y[4]
        return p1, p2, p3, p4, p5, pipe, sigma

    def balance(self, y, modes, epoch, layer):
        """(S̈, q̇, R, T_r, R_cap, T_cap): the accelerations and the soil resistances (§5-§7).

        A sliding DOF feels mode·capacity; a stuck one the reaction that keeps its acceleration
        zero, given the other DOF's mode.
        """
        p1, p2, p3, p4, p5, pipe, _ = self.forces(y, epoch, layer)
        L, h, m, Iy, c1, c2 = self.L, self.h, self.m, self.Iy, self.c1, self.c2
        r_cap = p2 + p3 + p4
        w = 1.0
        if self.c.torque_mode == "reaction" and modes[0] == STUCK and r_cap > 0.0:
            w = min(max(self.drive, 0.0), r_cap) / r_cap
        t_cap = p1 * L / 2 + w * (p2 * h + p3 * h / 2 + p4 * h / 2) + p5 * L / 2
        t_drive = self.F * L / 2 + pipe
        sd, q = y[3], y[5]
        f1 = self.drive + m * c2 * q * q  # row 1 without R
        f2 = t_drive - m * c2 * q * sd  # row 2 without T_r
        mt, mr = modes
        if mt != STUCK and mr != STUCK:
            R, Tr = mt * r_cap, mr * t_cap
            b1, b2 = f1 - R, f2 - Tr
            # [m, −m c1; −m c1, Iy] [S̈, q̇] = [b1, b2]
            s_dd = (Iy * b1 + m * c1 * b2) / self.det
            q_d = (m * c1 * b1 + m * b2) / self.det
        elif mt == STUCK and mr != STUCK:
            Tr = mr * t_cap
            s_dd = 0.0
            q_d = (f2 - Tr) / Iy
            R = f1 + m * c1 * q_d
        elif mt != STUCK and mr == STUCK:
            R = mt * r_cap
            q_d = 0.0
            s_dd = (f1 - R) / m
            Tr = f2 + m * c1 * s_dd
        else:
            s_dd = q_d = 0.0
            R, Tr = f1, f2
        return s_dd, q_d, R, Tr, r_cap, t_cap

    def rhs(self, y, modes, epoch, layer):
        s_dd, q_d = self.balance(y, modes, epoch, layer)[:2]
        beta = self.alpha + y[4]
        sd = y[3]
        return [sd * math.cos(beta), sd * math.sin(beta), sd, s_dd, y[5], q_d]

    def decide(self, y, modes, epoch, layer, forced=None):
        """§7: a stuck DOF starts sliding in the sign of its reaction when |reaction| > capacity.

        The DOFs are decided in turn (translation, then rotation) until neither changes.
        ``forced`` = (dof, sign) starts a DOF whose threshold event was just located (where
        |reaction| − capacity is zero to round-off).
        """
        modes = list(modes)
        started = []
        if forced is not None:
            modes[forced[0]] = forced[1]
            started.append(forced[0])
        for _ in range(3):
            changed = False
            _, _, R, Tr, r_cap, t_cap = self.balance(y, modes, epoch, layer)
            if modes[0] == STUCK and abs(R) > r_cap:
                modes[0] = 1 if R > 0 else -1
                started.append(0)
                changed = True
                _, _, R, Tr, r_cap, t_cap = self.balance(y, modes, epoch, layer)
            if modes[1] == STUCK and abs(Tr) > t_cap:
                modes[1] = 1 if Tr > 0 else -1
                started.append(1)
                changed = True
            if not changed:
                break
        return tuple(modes), started


# ---------------------------------------------------------------------------------------------
# Integrators: scipy's solve_ivp, or a fixed-step classical RK4 with event location
# ---------------------------------------------------------------------------------------------


@dataclass
class Segment:
    t: np.ndarray  # accepted step times, start and end included
    y: np.ndarray  # (6, n) states at t
    event: Optional[int]  # index of the terminal event, or None if t1 was reached
    t_event: float
    y_event: Optional[np.ndarray]
    nfev: int
    sol: Optional[Callable]  # dense output, if asked for


@dataclass(frozen=True)
class Integrator:
    """``method`` is a solve_ivp method (RK45, DOP853, ...) or "RK4" (fixed step ``dt``)."""

    method: str = "DOP853"
    rtol: float = 1e-12
    atol: float = 1e-14
    dt: float = 1e-3
    dense: bool = False

    def run(self, fun, t0, t1, y0, events) -> Segment:
        if self.method == "RK4":
            return rk4_segment(fun, t0, t1, y0, events, self.dt)
        sol = solve_ivp(
            fun,
            (t0, t1),
            y0,
            method=self.method,
            rtol=self.rtol,
            atol=self.atol,
            events=events,
            dense_output=self.dense,
        )
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
        event, t_event, y_event = None, t1, None
        if sol.status == 1:
            first = min(
                (te[0], i) for i, te in enumerate(sol.t_events) if len(te) and events[i].terminal
            )
            event = first[1]
            t_event = first[0]
            y_event = np.array(sol.y_events[event][0])
        return Segment(sol.t, sol.y, event, t_event, y_event, sol.nfev, sol.sol)


def _crossed(g0: float, g1: float, direction: float) -> bool:
    up = g0 <= 0.0 <= g1 and g0 != g1
    down = g0 >= 0.0 >= g1 and g0 != g1
    return (up and direction > 0) or (down and direction < 0) or ((up or down) and direction == 0)


def rk4_segment(fun, t0, t1, y0, events, dt) -> Segment:
    """Classical RK4 at a fixed step dt (the last step shortened to end at t1).

    After each step the event functions are checked for a sign change in their direction; the
    earliest root is located with brentq on the cubic Hermite interpolant of the step (which
    needs f at the step end: one RHS evaluation), and the state at the event is recomputed by
    an RK4 step of the located length from the step start (four evaluations). Every RHS
    evaluation is counted.
    """
    nfev = 0

    def f(t, y):
        nonlocal nfev
        nfev += 1
        return np.asarray(fun(t, y), dtype=float)

    def step(t, y, k1, hh):
        k2 = f(t + hh / 2, y + hh / 2 * k1)
        k3 = f(t + hh / 2, y + hh / 2 * k2)
        k4 = f(t + hh, y + hh * k3)
        return y + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    ts, ys = [t0], [np.array(y0, dtype=float)]
    t, y = t0, np.array(y0, dtype=float)
    k1 = f(t, y)
    g_old = [ev(t, y) for ev in events]
    while t < t1:
        hh = min(dt, t1 - t)
        if t1 - (t + hh) < 1e-12 * max(1.0, abs(t1)):
            hh = t1 - t
        y_new = step(t, y, k1, hh)
        t_new = t + hh
        g_new = [ev(t_new, y_new) for ev in events]
        hits = [i for i, ev in enumerate(events) if _crossed(g_old[i], g_new[i], ev.direction)]
        if hits:
            f_new = f(t_new, y_new)

            def hermite(tau):
                s = tau / hh
                h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
                h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
                return h00 * y + h10 * hh * k1 + h01 * y_new + h11 * hh * f_new

            roots = []
            for i in hits:
                gi = lambda tau, i=i: events[i](t + tau, hermite(tau))
                a, b = gi(0.0), gi(hh)
                if a == 0.0:
                    tau = 0.0
                elif a * b > 0.0:
                    tau = hh  # the interpolant disagrees with the step end: take the end
                else:
                    tau = brentq(gi, 0.0, hh, xtol=1e-15, rtol=4 * np.finfo(float).eps)
                roots.append((tau, i))
            tau, i = min(roots)
            y_ev = step(t, y, k1, tau) if tau > 0 else y.copy()
            ts.append(t + tau)
            ys.append(y_ev)
            return Segment(np.array(ts), np.array(ys).T, i, t + tau, y_ev, nfev, None)
        t, y = t_new, y_new
        ts.append(t)
        ys.append(y)
        k1 = f(t, y)
        g_old = g_new
    return Segment(np.array(ts), np.array(ys).T, None, t1, None, nfev, None)


# ---------------------------------------------------------------------------------------------
# The hybrid driver (§7)
# ---------------------------------------------------------------------------------------------


@dataclass
class Result:
    summary: dict
    events: list  # (t, label)
    nfev: int
    steps: int
    end_reason: str


def _event(fun, direction):
    fun.terminal = True
    fun.direction = direction
    return fun


def simulate(stage: Stage, integ: Integrator = Integrator()) -> Result:
    """Runs one stage; returns the docs/model.md §9 summary quantities, events and counts."""
    model = Model(stage)
    t = 0.0
    y = np.zeros(6)
    epoch = 0
    layer = model.layer_index(0, model.depth(y))
    log = []
    modes, started = model.decide(y, (STUCK, STUCK), epoch, layer)
    for dof in started:
        log.append((0.0, ("translation_start", "rotation_start")[dof]))
    nfev = steps = 0
    peaks = Peaks(model)
    peaks.point(y, epoch, layer)
    p1_initial = model.forces(y, epoch, layer)[0]
    changes = [tc for tc, _ in stage.changes]
    end_reason = "time_limit"
    while True:
        pending = epoch < len(changes)
        if modes == (STUCK, STUCK) and not pending:
            end_reason = "equilibrium"
            break
        t_stop = min(changes[epoch], stage.t_max_s) if pending else stage.t_max_s
        md, ep, ly = modes, epoch, layer

        def fun(_t, yy, md=md, ep=ep, ly=ly):
            return model.rhs(yy, md, ep, ly)

        events, kinds = [], []
        for dof, vel in ((0, 3), (1, 5)):
            if md[dof] != STUCK:
                # velocity zero, crossed against the sliding sign
                events.append(_event(lambda _t, yy, vel=vel: yy[vel], -md[dof]))
                kinds.append(("stop", dof))
            else:
                # |reaction| − capacity, crossed upward
                def g(_t, yy, dof=dof):
                    b = model.balance(yy, md, ep, ly)
                    return abs(b[2 + dof]) - b[4 + dof]

                events.append(_event(g, 1.0))
                kinds.append(("start", dof))
        tops = model.epochs[ep]
        if ly > 0:
            top = tops[ly][0]
            events.append(_event(lambda _t, yy, top=top: model.depth(yy) - top, -1.0))
            kinds.append(("layer", -1))
        if ly + 1 < len(tops):
            top = tops[ly + 1][0]
            events.append(_event(lambda _t, yy, top=top: model.depth(yy) - top, 1.0))
            kinds.append(("layer", +1))

        seg = integ.run(fun, t, t_stop, y, events)
        nfev += seg.nfev
        steps += len(seg.t) - 1
        peaks.segment(seg, ep, ly, integ.dense)
        if seg.event is None:
            t = t_stop
            y = np.array(seg.y[:, -1])
            if t >= stage.t_max_s:
                break
            epoch += 1
            layer = model.layer_index(epoch, model.depth(y))
            log.append((t, "geology_change"))
            modes, started = model.decide(y, modes, epoch, layer)
        else:
            t = seg.t_event
            y = np.array(seg.y_event)
            kind, arg = kinds[seg.event]
            forced = None
            modes = list(modes)
            if kind == "stop":
                y[3 if arg == 0 else 5] = 0.0
                modes[arg] = STUCK
                log.append((t, ("translation_stop", "rotation_stop")[arg]))
            elif kind == "start":
                b = model.balance(y, modes, epoch, layer)
                forced = (arg, 1 if b[2 + arg] > 0 else -1)
            else:
                layer += arg
                log.append((t, "layer_crossed"))
            modes, started = model.decide(y, tuple(modes), epoch, layer, forced)
        for dof in started:
            log.append((t, ("translation_start", "rotation_start")[dof]))
        peaks.point(y, epoch, layer)
        if len(log) > 10_000:
            raise RuntimeError(f"chattering at t = {t}")

    def last(label):
        ts = [te for te, k in log if k == label]
        return ts[-1] if ts else None

    starts = [te for te, k in log if k == "rotation_start"]
    summary = {
        "x_final_m": y[0],
        "z_final_m": y[1],
        "s_final_m": y[2],
        "theta_final_deg": math.degrees(y[4]),
        "v_xi_max_m_s": peaks.best["v_xi"],
        "v_zeta_max_m_s": peaks.best["v_zeta"],
        "q_max_deg_s": math.degrees(peaks.best["q"]),
        "p1_initial_n": p1_initial,
        "p1_max_n": peaks.best["p1"],
        "p2_max_n": peaks.best["p2"],
        "t_translation_stop_s": last("translation_stop"),
        "t_rotation_start_s": starts[0] if starts else None,
        "t_rotation_stop_s": last("rotation_stop"),
        "t_end_s": t,
        "end_reason": end_reason,
    }
    return Result(summary, log, nfev, steps, end_reason)


class Peaks:
    """Running maxima of |v_ξ|, |v_ζ|, |q|, P1 and P2 over step points (and, with dense output,
    refined between them by a bounded scalar search on the interpolant)."""

    def __init__(self, model: Model):
        self.model = model
        self.best = {"v_xi": 0.0, "v_zeta": 0.0, "q": 0.0, "p1": 0.0, "p2": 0.0}

    def values(self, y, epoch, layer):
        beta = self.model.alpha + y[4]
        p = self.model.forces(y, epoch, layer)
        return {
            "v_xi": abs(y[3] * math.cos(beta)),
            "v_zeta": abs(y[3] * math.sin(beta)),
            "q": abs(y[5]),
            "p1": p[0],
            "p2": p[1],
        }

    def point(self, y, epoch, layer):
        for k, v in self.values(y, epoch, layer).items():
            self.best[k] = max(self.best[k], v)

    def segment(self, seg: Segment, epoch, layer, dense):
        n = seg.y.shape[1]
        if not dense or seg.sol is None or n < 2:
            for j in range(n):
                self.point(seg.y[:, j], epoch, layer)
            return
        t0, t1 = seg.t[0], seg.t_event if seg.event is not None else seg.t[-1]
        grid = np.union1d(np.linspace(t0, t1, 801), seg.t[seg.t <= t1])
        ys = seg.sol(grid)
        ys[:, -1] = seg.y_event if seg.y_event is not None else seg.y[:, -1]
        for k in self.best:
            vals = np.array([self.values(ys[:, j], epoch, layer)[k] for j in range(len(grid))])
            j = int(np.argmax(vals))
            best = vals[j]
            if 0 < j < len(grid) - 1:
                res = minimize_scalar(
                    lambda tt: -self.values(seg.sol(tt), epoch, layer)[k],
                    bounds=(grid[j - 1], grid[j + 1]),
                    method="bounded",
                    options={"xatol": 1e-13},
                )
                best = max(best, -res.fun)
            self.best[k] = max(self.best[k], best)


# ---------------------------------------------------------------------------------------------
# docs/model.md §11
# ---------------------------------------------------------------------------------------------

COLUMNS = [
    "x_final_m",
    "z_final_m",
    "s_final_m",
    "theta_final_deg",
    "v_xi_max_m_s",
    "v_zeta_max_m_s",
    "q_max_deg_s",
    "p1_initial_n",
    "p1_max_n",
    "p2_max_n",
    "t_translation_stop_s",
    "t_rotation_stop_s",
]

# docs/model.md §11, as printed (V2 to 5 digits, the others to 6).
EXPECTED = {
    "V1": [0.140156, 0.0810620, 0.161910, 11.1434, 1.94737, 1.12597, 13.1217, 1225.00, 1263.50,
           331.760, 0.113062, 1.34967],
    "V2": [0.13647, 0.083425, 0.15998, 11.386, 1.9031, 1.1521, 92.56, 1225.0, 1264.6, 332.18,
           0.11305, 0.2134],
    "V3": [0.126521, 0.0731502, 0.146145, 3.46112, 1.91556, 1.10722, 3.67604, 1225.00, 3009.75,
           688.478, 0.106604, 1.40110],
    "V4": [0.209975, 0.0685148, 0.220871, 16.7329, 2.91640, 0.950961, 19.8704, 575.000, 607.545,
           262.800, 0.113102, 1.33489],
    "V5": [0.107184, 0.0619439, 0.123796, 9.57124, 1.85558, 1.07225, 11.4765, 1985.05, 2042.88,
           474.159, 0.0905826, 1.32777],
}


# Not a docs/model.md case: mudpen's own numbers for examples/layered-seabed.toml (soft over paper-a,
# boundary at 1.04 m, crossed at t = 0.0555 s), at rtol 1e-12, atol 1e-14, 0.1 ms output grid,
# as a cross-check of the layer-boundary events, which V1-V5 do not exercise.
MUDPEN_LAYERED = [0.141166295, 0.081690515, 0.163098981, 11.162390097, 1.975741961,
                  1.142922487, 13.159793151, 575.0, 1263.802994518, 331.872607277,
                  0.112512478, 1.333030166]


def layered_case() -> Stage:
    return Stage(layers=((0.0, preset("soft")), (1.04, preset("paper-a"))))


def verification_cases() -> dict:
    v1 = Stage()
    return {
        "V1": v1,
        "V2": replace(
            v1,
            constants=replace(Constants(), pitch_inertia_kg_m2=20.0, cg_x_m=0.05, cg_z_m=-0.03),
        ),
        "V3": replace(v1, changes=((0.05, ((0.0, preset("middle")),)),)),
        "V4": replace(
            v1,
            propulsion_n=3500.0,
            guiding_angle_rad=math.pi / 10,
            layers=((0.0, preset("soft")),),
        ),
        "V5": replace(
            v1,
            constants=replace(
                Constants(),
                k1=2e5,
                k2=1e4,
                n4=0.6,
                pipe_law="lateral",
                torque_mode="reaction",
            ),
            propulsion_n=3500.0,
            layers=((0.0, Soil(15_000.0, 19_000.0, math.radians(19.0), None)),),
        ),
    }


def sig_digits_agree(got: float, want: float, digits: int) -> bool:
    """Whether got agrees with want to `digits` significant digits: within half a unit of the
    `digits`-th significant digit of want (docs/model.md's "match to 4 significant digits")."""
    if want == 0:
        return got == 0
    e = math.floor(math.log10(abs(want)))
    return abs(got - want) <= 0.5 * 10.0 ** (e - digits + 1)


def verify(integ: Integrator) -> bool:
    print(f"docs/model.md §11 with {integ.method} at rtol {integ.rtol:g}, atol {integ.atol:g}")
    ok_all = True
    cases = [(name, stage, EXPECTED[name], "docs/model.md") for name, stage in verification_cases().items()]
    cases.append(("layered (cross-check)", layered_case(), MUDPEN_LAYERED, "mudpen"))
    for name, stage, expected, source in cases:
        res = simulate(stage, integ)
        s = res.summary
        digits = 3 if name == "V2" else 4
        bad = []
        events = " ".join(k for _, k in res.events)
        print(f"\n{name}  ({res.end_reason}, rotation starts at t = {s['t_rotation_start_s']}; {events})")
        print(f"  {'quantity':22} {'python':>14} {source:>12} {'rel err':>9}  {digits} digits")
        for col, want in zip(COLUMNS, expected):
            got = s[col]
            rel = abs(got - want) / abs(want)
            ok = sig_digits_agree(got, want, digits)
            bad += [] if ok else [col]
            print(f"  {col:22} {got:14.7g} {want:12.7g} {rel:9.1e}  {'ok' if ok else 'MISMATCH'}")
        ok_case = not bad and s["t_rotation_start_s"] == 0.0 and res.end_reason == "equilibrium"
        ok_all &= ok_case
        print(f"  -> {'match' if ok_case else 'MISMATCH: ' + ', '.join(bad)}")
    return ok_all


# ---------------------------------------------------------------------------------------------
# Timing and RHS counts (README.md)
# ---------------------------------------------------------------------------------------------

MUDPEN_RTOL_1E6 = {"steps": 26, "rhs_evals": 182, "events": 4, "theta_final_deg": 11.1434499581}


def bench(runs: int) -> None:
    stage = Stage()
    ref = simulate(stage, Integrator("DOP853", 1e-13, 1e-15)).summary["theta_final_deg"]
    print(f"reference θ_final (DOP853, rtol 1e-13): {ref:.10f} deg")
    target = abs(MUDPEN_RTOL_1E6["theta_final_deg"] - ref)
    print(
        f"mudpen at rtol 1e-6: {MUDPEN_RTOL_1E6['steps']} steps, "
        f"{MUDPEN_RTOL_1E6['rhs_evals']} RHS evaluations, {MUDPEN_RTOL_1E6['events']} events, "
        f"θ_final {MUDPEN_RTOL_1E6['theta_final_deg']:.6f} deg: error {target:.2e} deg"
    )

    integ = Integrator("RK45", 1e-6, 1e-8)
    res = simulate(stage, integ)
    for _ in range(3):
        simulate(stage, integ)  # warm-up
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        simulate(stage, integ)
        times.append(time.perf_counter() - t0)
    ms = statistics.median(times) * 1e3
    n_ev = len([e for e in res.events if e[0] > 0.0])
    print(
        f"\nscipy solve_ivp RK45, rtol 1e-6, atol 1e-8, V1 baseline, {runs} runs: "
        f"median {ms:.2f} ms per stage (min {min(times) * 1e3:.2f}, max {max(times) * 1e3:.2f})"
    )
    print(
        f"  {res.steps} steps, {res.nfev} RHS evaluations, {n_ev} events after t = 0, "
        f"θ_final {res.summary['theta_final_deg']:.6f} deg "
        f"(error {abs(res.summary['theta_final_deg'] - ref):.2e} deg)"
    )

    print(
        f"\nSettings reaching mudpen's θ_final error ({target:.2e} deg). 'reliable': the loosest "
        "setting from which every tighter one in the sweep also reaches it; 'cheapest': the "
        "fewest RHS evaluations of any setting that reaches it (may be a lucky cancellation)."
    )
    print(f"  {'method':8} {'':10} {'setting':>16} {'steps':>6} {'nfev':>6} {'θ error (deg)':>14}")

    def sweep(label, settings):
        """settings: loose to tight."""
        rows = []
        for setting, integ in settings:
            r = simulate(stage, integ)
            rows.append((setting, r.steps, r.nfev, abs(r.summary["theta_final_deg"] - ref)))
        passing = [row for row in rows if row[3] <= target]
        reliable = None
        for row in reversed(rows):
            if row[3] > target:
                break
            reliable = row
        for kind, row in (("reliable", reliable), ("cheapest", min(passing, key=lambda r: r[2], default=None))):
            if row is None:
                print(f"  {label:8} {kind:10} {'none in range':>16}")
            else:
                print(f"  {label:8} {kind:10} {row[0]:>16} {row[1]:6d} {row[2]:6d} {row[3]:14.2e}")

    tols = [10.0 ** (-k / 8) for k in range(24, 97)]  # 1e-3 … 1e-12, 8 per decade
    sweep("RK45", [(f"rtol {r:.2e}", Integrator("RK45", r, r * 1e-2)) for r in tols])
    sweep("DOP853", [(f"rtol {r:.2e}", Integrator("DOP853", r, r * 1e-2)) for r in tols])
    dts = [10.0 ** (-k / 16) for k in range(32, 65)]  # 1e-2 … 1e-4 s, 16 per decade
    sweep("RK4", [(f"dt {d:.2e} s", Integrator("RK4", dt=d)) for d in dts])
    print(
        f"  {'mudpen':8} {'':10} {'Tsit5 rtol 1e-6':>16} {MUDPEN_RTOL_1E6['steps']:6d} "
        f"{MUDPEN_RTOL_1E6['rhs_evals']:6d} {target:14.2e}"
    )


def main(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bench", action="store_true", help="time RK45 at rtol 1e-6 and compare RHS counts")
    ap.add_argument("--runs", type=int, default=50, help="timed runs for --bench (default 50)")
    ap.add_argument("--method", default="DOP853", help="solve_ivp method for the table")
    ap.add_argument("--rtol", type=float, default=1e-12, help="rtol for the table")
    ap.add_argument("--atol", type=float, default=1e-14, help="atol for the table")
    args = ap.parse_args(argv)
    if args.bench:
        bench(args.runs)
        return 0
    ok = verify(Integrator(args.method, args.rtol, args.atol, dense=True))
    print("\nall cases match" if ok else "\nSOME CASES DO NOT MATCH")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
