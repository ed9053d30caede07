"""An independent reference: the averaged plant integrated by ``scipy.integrate.solve_ivp``.

Written from the equations of ``model.md`` / :mod:`parkact_plant.kernel` (not from the
kernel's code), for validating the kernel's exact-discretisation scheme and for the
benchmark. Continuous dynamics per runner mode, the hybrid events (stiction stop and
breakaway, the P block, the spring's preload breakaway, the latch) as ``solve_ivp`` events,
and a piecewise-constant voltage schedule. Covers what an open-loop spring-load and shift
cycle meets: the bridge enabled throughout, the magnet powered, no faults.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from .params import PlantParams

SEPARATE, SPLIT, LATCHED = "separate", "split", "latched"


class ReferenceModel:
    def __init__(self, p: PlantParams):
        self.p = p
        m, t, ru, sp = p.motor, p.transmission, p.runners, p.spring
        self.R, self.L, self.kt = m.resistance_ohm, m.inductance_h, m.torque_constant_nm_per_a
        self.beta, self.i0 = m.viscous_nm_s_per_rad, m.no_load_current_a
        self.tr, self.eta = t.ratio_m_per_rad, t.efficiency
        self.j_c = m.inertia_kg_m2 + (ru.drive_runner_mass_kg + ru.cable_runner_mass_kg) * self.tr ** 2
        self.j_s = m.inertia_kg_m2 + ru.drive_runner_mass_kg * self.tr ** 2
        self.t_st, self.t_dy = ru.friction_static_nm, ru.friction_dynamic_nm
        self.fc_st, self.fc_dy = ru.cable_friction_static_n, ru.cable_friction_dynamic_n
        self.k, self.x0, self.s_load = sp.stiffness_n_per_m, sp.preload_m, sp.loading_stroke_m
        self.gb = p.gearbox

    def motor_torque(self, i):
        return self.kt * (i - math.copysign(self.i0, i)) if abs(i) > self.i0 else 0.0

    # ---------------------------------------------------------------- right-hand sides
    def rhs(self, mode, direction, stuck, v):
        R, L, kt, tr, eta = self.R, self.L, self.kt, self.tr, self.eta

        def f(t, y):
            i, w, r, c = y
            di = (v - R * i - kt * (0.0 if stuck else w)) / L
            if stuck:
                return [di, 0.0, 0.0, 0.0]
            drag = kt * self.i0 * direction + self.beta * w + self.t_dy * direction
            if mode == LATCHED:
                drag += direction * tr / eta * (self.gb.force_n(c, direction) + self.fc_dy)
                j = self.j_c
            else:                     # split, cable held on the P block by the spring
                f_sp = self.k * (self.x0 + self.s_load - (r - c))
                drag -= tr * f_sp * (eta if direction > 0 else 1.0 / eta)
                j = self.j_s
            dw = (kt * i - drag) / j
            return [di, dw, tr * w, tr * w if mode == LATCHED else 0.0]
        return f

    def breakaway(self, mode, y):
        """Direction the held motor breaks away in (+1, -1), or 0."""
        i, w, r, c = y
        tm = self.motor_torque(i)
        tr, eta = self.tr, self.eta
        if mode == SEPARATE:              # on the relaxed spring's seat, cable on the block
            return -1 if -tm > self.t_st + tr / eta * self.k * self.x0 else (1 if tm > self.t_st else 0)
        if mode == SPLIT:
            f_sp = self.k * (self.x0 + self.s_load - (r - c))
            if tm + eta * tr * f_sp > self.t_st:
                return 1
            return -1 if -tm - tr * f_sp / eta > self.t_st else 0
        res_p = self.t_st + tr / eta * (self.gb.force_n(c, 1) + self.fc_st)
        res_m = self.t_st + tr / eta * (self.gb.force_n(c, -1) + self.fc_st)
        if tm > res_p:
            return 1
        if -tm > res_m and c > 0.0:
            return -1
        return 0

    # ---------------------------------------------------------------- integration
    def simulate(self, schedule, period_s: float, rtol: float = 1e-6, atol=(1e-6, 1e-4, 1e-9, 1e-9)):
        """``schedule``: volts per control period. Returns rows ``(t, cable, runner, current)``
        at the end of each period, like ``Plant.run_schedule``."""
        p = self.p
        c0 = p.initial_cable_position_m
        if p.initial_spring_loaded:
            mode, y = LATCHED, np.array([0.0, 0.0, c0, c0])
        else:
            mode, y = SEPARATE, np.array([0.0, 0.0, c0 + self.s_load, c0])
        stuck, direction = True, 1
        out = []
        t = 0.0
        nfev = 0
        for k, v in enumerate(schedule):
            t_end = (k + 1) * period_s
            while t < t_end - 1e-12:
                if stuck:
                    d = self.breakaway(mode, y)
                    if d:
                        stuck, direction = False, d
                        if mode == SEPARATE:
                            mode = SPLIT
                events = self._events(mode, direction, stuck)
                sol = solve_ivp(self.rhs(mode, direction, stuck, v), (t, t_end), y, method="LSODA",
                                rtol=rtol, atol=atol, events=events)
                nfev += sol.nfev
                if sol.status == 1:       # an event ended the segment
                    hit = next(n for n, te in enumerate(sol.t_events) if len(te))
                    t = float(sol.t_events[hit][0])
                    y = np.array(sol.y_events[hit][0])
                    mode, stuck, direction, y = self._handle(events[hit].__name__, mode, direction, y)
                else:
                    t, y = t_end, sol.y[:, -1]
            out.append((t_end, y[3], y[2], y[0]))
        self.nfev = nfev
        return np.array(out)

    def _events(self, mode, direction, stuck):
        evs = []
        if stuck:
            def unstick(t, y):            # torque reaches a breakaway threshold
                return 1.0 if self.breakaway(mode, y) == 0 else -1.0
            unstick.terminal = True
            evs.append(unstick)
            return evs

        def stop(t, y):
            return y[1] - direction * self.p.runners.stopped_speed_rad_s * 0.0
        stop.terminal = True
        stop.direction = -direction
        evs.append(stop)
        if mode == SPLIT:
            def latch(t, y):
                return y[2] - y[3]
            latch.terminal = True
            latch.direction = -1
            evs.append(latch)
        if mode == LATCHED and direction < 0:
            def block(t, y):
                return y[3]
            block.terminal = True
            block.direction = -1
            evs.append(block)
        return evs

    def _handle(self, name, mode, direction, y):
        if name == "unstick":
            return mode, True, direction, y            # re-evaluated at the loop head
        if name == "latch":
            y = y.copy()
            y[2] = y[3]
            w = y[1] * self.j_s / self.j_c
            y[1] = 0.0 if y[3] <= 0.0 else w
            return LATCHED, y[1] == 0.0, direction, y
        if name == "block":
            y = y.copy()
            y[1] = 0.0
            y[3] = 0.0
            y[2] = 0.0
            return mode, True, direction, y
        # stop: through zero speed
        y = y.copy()
        y[1] = 0.0
        return mode, True, direction, y
