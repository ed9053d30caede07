"""The plant's substep integrator: motor, transmission, runners, spring, latch, friction, loads.

Model: ``../shared/spec/model.md`` (thesis ch. 3). Everything here works on flat float
arrays so that numba can compile it (see :mod:`parkact_plant.jit`); the typed, validated
view of the parameters is :mod:`parkact_plant.params`, the user API :mod:`parkact_plant.plant`.

Scheme
------
Between events the motor is linear: with ``z = [i, omega, r]`` (A, rad/s, m) and the input
``u = [V, T_ext]`` held over a substep,

    L di/dt = V - R i - kv omega,     J dω/dt = kt i - beta omega - T_ext,     dr/dt = tr omega,

so ``z+ = Ad z + Bd u`` with ``Ad = exp(A dt)`` (exact discretisation, precomputed in
:mod:`parkact_plant.discretize`). ``T_ext`` gathers what is nonlinear and is frozen over a
substep: the no-load-current threshold ``i0``, Coulomb friction, the gearbox force, the
spring. Events — stick/slip, end stops, the P block, latch capture and release, the spring's
cage — are handled at substep ends, inelastically, and their kinetic-energy loss is booked.

Runner modes: ``LATCHED`` (runners locked, r == c), ``CAGED`` (spring relaxed in its cage,
r == c + s_load, the runners move as one unless the motor overcomes the preload against the
P block), ``SPLIT`` (spring compressed by 0 < delta < s_load, two bodies).

No-load current ``i0`` (3.1): at rest the motor makes torque only beyond ``|i| > i0``; turning,
``kt i0`` opposes the motion like the bearing friction it stands for.

Efficiency: the transmission's losses depend on the power flow. A resistance F (gearbox,
cable friction) or the spring being compressed costs the motor ``F tr / eta``; the spring
back-driving the motor delivers ``eta F tr`` (thesis eq. 3.8 and model.md §3).
"""
import math

import numpy as np

from .jit import njit

# ---- state vector -------------------------------------------------------------------
S_I = 0          # motor current, A
S_W = 1          # motor speed, rad/s
S_R = 2          # drive-runner position, m
S_C = 3          # cable position, m (0 = P)
S_VC = 4         # cable speed, m/s
S_MODE = 5       # runner mode (below)
S_STUCK_M = 6    # 1: motor side held by static friction / a stop
S_STUCK_C = 7    # 1: cable runner held (split mode)
S_DIR = 8        # direction of the last motor motion, +-1
S_REL_T = 9      # time the latch has been without magnet power, s
S_T = 10         # plant time, s
S_E_IN = 11      # J, electrical energy into the motor terminals, integral of V i
S_E_CU = 12      # J, copper loss, integral of R i^2
S_E_LOSS = 13    # J, mechanical dissipation: i0, viscous, friction, transmission, impacts
S_E_LOAD = 14    # J, work done against the gearbox
S_V_MEAN = 15    # V, mean terminal voltage over the last advance
S_I_PEAK = 16    # A, peak |i| over the last advance
S_F_SP = 17      # N, spring force between the runners (0 when caged)
S_F_GB = 18      # N, gearbox resistance acting on the cable (signed, opposing motion)
N_STATE = 19

LATCHED = 0      # runners locked by the latch, r == c, spring fully loaded
CAGED = 1        # spring relaxed, the drive runner pushing the cable runner through it, r == c + s_load
SPLIT = 2        # spring compressed by 0 < delta < s_load between two independent runners
SEPARATE = 3     # spring relaxed, the runners apart (r > c + s_load) or just touching

# ---- constants vector -----------------------------------------------------------------
K_R = 0
K_L = 1
K_KT = 2
K_J_COUPLED = 3   # motor + both runners reflected, kg m^2
K_J_SPLIT = 4     # motor + drive runner reflected
K_BETA = 5
K_I0 = 6
K_TR = 7          # m/rad
K_ETA = 8         # gear x screw efficiency
K_R_MIN = 9
K_R_MAX = 10
K_M_CABLE = 11
K_T_STATIC = 12
K_T_DYNAMIC = 13
K_F_C_STATIC = 14
K_F_C_DYNAMIC = 15
K_W_STOP = 16
K_VC_STOP = 17
K_K_SPRING = 18
K_X0 = 19
K_S_LOAD = 20
K_RELEASE_DELAY = 21
K_CAPTURE_GAP = 22
K_F_PWM = 23
K_V_DIODE = 24
K_V_UNDER = 25
K_V_RAIL = 26     # V the freewheel diodes clamp to: the rail, held by the bulk capacitor
N_CONST = 27

# ---- inputs vector ----------------------------------------------------------------------
U_V_CMD = 0       # V, asked mean voltage
U_ENABLE = 1      # 1: bridge enabled
U_SUPPLY = 2      # V, supply voltage now
U_MAGNET = 3      # 1: magnet powered
U_BLOCKED = 4     # 1: cable blocked where it is
U_SWITCHING = 5   # 1: switching PWM, 0: averaged
N_INPUT = 6


@njit
def sgn(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit
def table_force(xs, fs, x):
    """Piecewise-linear table lookup, right-continuous at repeated abscissae, clamped."""
    n = xs.shape[0]
    if x <= xs[0]:
        return fs[0]
    if x >= xs[n - 1]:
        return fs[n - 1]
    k = 0
    while k < n - 2 and xs[k + 1] <= x:
        k += 1
    x0 = xs[k]
    x1 = xs[k + 1]
    if x1 <= x0:
        return fs[k + 1]
    return fs[k] + (fs[k + 1] - fs[k]) * (x - x0) / (x1 - x0)


@njit
def gearbox_force(tables, c, direction):
    """Gearbox resistance magnitude (N) at cable position c moving in ``direction``."""
    if direction >= 0.0:
        return table_force(tables[0], tables[1], c)
    return table_force(tables[2], tables[3], c)


@njit
def pwm_on_time(t, period, duty):
    """Time the sign-magnitude PWM output has been on from 0 to t (edge-aligned, on first)."""
    n = math.floor(t / period)
    frac = t - n * period
    return n * duty * period + min(frac, duty * period)


@njit
def spring_force(k, s_load, x0, r, c):
    """Spring force (N) pushing the runners apart, and its compression delta (m)."""
    delta = s_load - (r - c)
    if delta <= 0.0:
        return 0.0, 0.0
    if delta > s_load:
        delta = s_load
    return k * (x0 + delta), delta


@njit
def spring_energy(k, x0, delta):
    """Energy stored in the spring beyond its caged preload, J."""
    return k * (x0 * delta + 0.5 * delta * delta)


@njit
def stored_energy(s, kc):
    """Magnetic + kinetic + spring energy of the state, J (for the energy balance)."""
    i = s[S_I]
    w = s[S_W]
    mode = int(s[S_MODE])
    e = 0.5 * kc[K_L] * i * i
    if mode == SPLIT or mode == SEPARATE:
        e += 0.5 * kc[K_J_SPLIT] * w * w + 0.5 * kc[K_M_CABLE] * s[S_VC] * s[S_VC]
        if mode == SEPARATE:
            return e
        _, delta = spring_force(kc[K_K_SPRING], kc[K_S_LOAD], kc[K_X0], s[S_R], s[S_C])
        e += spring_energy(kc[K_K_SPRING], kc[K_X0], delta)
    else:
        e += 0.5 * kc[K_J_COUPLED] * w * w
        if mode == LATCHED:
            e += spring_energy(kc[K_K_SPRING], kc[K_X0], kc[K_S_LOAD])
    return e


@njit
def motor_torque(kt, i0, i):
    """T_m = kt (i - sign(i) i0), zero while |i| <= i0 (no-load current threshold, 3.1)."""
    if abs(i) > i0:
        return kt * (i - i0 * sgn(i))
    return 0.0


@njit
def _cable_step(s, kc, tables, f_sp, dt, blocked):
    """Cable runner alone: the spring pushes it toward P with f_sp; returns (load work, loss)."""
    m_c = kc[K_M_CABLE]
    c = s[S_C]
    vc = s[S_VC]
    if blocked:
        s[S_VC] = 0.0
        s[S_STUCK_C] = 1.0
        return 0.0, 0.5 * m_c * vc * vc
    fc_st = kc[K_F_C_STATIC]
    if s[S_STUCK_C] > 0.5:
        if c > 0.0 and f_sp > fc_st + gearbox_force(tables, c, -1.0):
            s[S_STUCK_C] = 0.0
            vc = 0.0
        else:
            s[S_VC] = 0.0
            return 0.0, 0.0
    loss = 0.0
    dir_c = sgn(vc) if vc != 0.0 else -1.0
    f_gb = gearbox_force(tables, c, dir_c)
    acc = (-f_sp - dir_c * (kc[K_F_C_DYNAMIC] + f_gb)) / m_c
    vc_new = vc + acc * dt
    c_new = c + vc_new * dt
    if vc_new * dir_c <= 0.0 or abs(vc_new) < kc[K_VC_STOP]:
        # the spring only pushes toward P: moving on toward P needs it to beat stiction
        if not (dir_c < 0.0 and vc_new < 0.0 and f_sp > fc_st + gearbox_force(tables, c_new, -1.0)
                and c_new > 0.0):
            loss += 0.5 * m_c * vc_new * vc_new
            vc_new = 0.0
            s[S_STUCK_C] = 1.0
    if c_new <= 0.0:
        c_new = 0.0
        loss += 0.5 * m_c * vc_new * vc_new
        vc_new = 0.0
        s[S_STUCK_C] = 1.0
    dc = abs(c_new - c)
    loss += kc[K_F_C_DYNAMIC] * dc
    s[S_C] = c_new
    s[S_VC] = vc_new
    s[S_F_GB] = -dir_c * f_gb
    return f_gb * dc, loss


@njit
def _free_step(s, ad, bd, v, t_ext):
    i = s[S_I]
    w = s[S_W]
    r = s[S_R]
    s[S_I] = ad[0, 0] * i + ad[0, 1] * w + ad[0, 2] * r + bd[0, 0] * v + bd[0, 1] * t_ext
    s[S_W] = ad[1, 0] * i + ad[1, 1] * w + ad[1, 2] * r + bd[1, 0] * v + bd[1, 1] * t_ext
    s[S_R] = ad[2, 0] * i + ad[2, 1] * w + ad[2, 2] * r + bd[2, 0] * v + bd[2, 1] * t_ext


@njit
def _stick(s, j):
    """The rotor stops dead (stiction took it, or an end stop): its kinetic energy, J/2 w^2,
    is what the stop dissipates (returned, J)."""
    lost = 0.5 * j * s[S_W] * s[S_W]
    s[S_W] = 0.0
    s[S_STUCK_M] = 1.0
    return lost


@njit
def _hold(s, stuck_a, stuck_b, i, v):
    """A substep stuck: the rotor held, the current follows the held-rotor ZOH."""
    s[S_I] = stuck_a * i + stuck_b * v
    s[S_W] = 0.0


@njit
def _moving(s, move, kt, i0):
    """A substep moving in ``move`` (+-1): the no-load current's torque kt i0 against it."""
    s[S_STUCK_M] = 0.0
    s[S_DIR] = move
    return kt * i0 * move


@njit
def advance(s, kc, u, tables, ad_c, bd_c, ad_s, bd_s, stuck_a, stuck_b, dt, n_sub):
    """Advance the state ``s`` in place by ``n_sub`` substeps of ``dt`` seconds.

    ``u`` is held over the whole call (zero-order hold of one control period).
    ``ad_c, bd_c`` / ``ad_s, bd_s``: exact discretisation for coupled / split runners;
    ``stuck_a, stuck_b``: the current's update with the rotor held, ``i+ = a i + b V``.
    """
    r_ohm = kc[K_R]
    kt = kc[K_KT]
    i0 = kc[K_I0]
    tr = kc[K_TR]
    eta = kc[K_ETA]
    t_st = kc[K_T_STATIC]
    t_dy = kc[K_T_DYNAMIC]
    fc_st = kc[K_F_C_STATIC]
    fc_dy = kc[K_F_C_DYNAMIC]
    k_sp = kc[K_K_SPRING]
    x0 = kc[K_X0]
    s_load = kc[K_S_LOAD]
    m_c = kc[K_M_CABLE]
    beta = kc[K_BETA]

    supply = u[U_SUPPLY]
    driven = u[U_ENABLE] > 0.5 and supply >= kc[K_V_UNDER]
    v_cmd = min(max(u[U_V_CMD], -supply), supply)
    magnet = u[U_MAGNET] > 0.5
    blocked = u[U_BLOCKED] > 0.5
    switching = u[U_SWITCHING] > 0.5
    period = 1.0 / kc[K_F_PWM]
    duty = abs(v_cmd) / supply if supply > 0.0 else 0.0
    v_clamp = kc[K_V_RAIL] + 2.0 * kc[K_V_DIODE]

    v_sum = 0.0
    i_peak = 0.0
    for _ in range(n_sub):
        t = s[S_T]
        mode = int(s[S_MODE])
        # -- latch: lets go release_delay after the magnet loses power
        if mode == LATCHED:
            if magnet:
                s[S_REL_T] = 0.0
            else:
                s[S_REL_T] += dt
                if s[S_REL_T] >= kc[K_RELEASE_DELAY]:
                    mode = SPLIT
                    s[S_VC] = tr * s[S_W]
                    s[S_STUCK_C] = 0.0 if s[S_VC] != 0.0 else 1.0
        # -- bridge: terminal voltage over this substep
        i = s[S_I]
        w = s[S_W]
        open_circuit = False
        if driven:
            if switching:
                on = pwm_on_time(t + dt, period, duty) - pwm_on_time(t, period, duty)
                v = sgn(v_cmd) * supply * on / dt
            else:
                v = v_cmd
        else:
            # bridge off: the current freewheels through the body diodes into the supply;
            # at zero current the terminals float at the back-emf unless it exceeds the clamp
            emf = kt * w
            if i > 0.0:
                v = -v_clamp
            elif i < 0.0:
                v = v_clamp
            elif abs(emf) > v_clamp:
                v = sgn(emf) * v_clamp
            else:
                v = emf
                open_circuit = True
        # -- motor torque at rest: only i - sign(i) i0 makes torque (no-load current, 3.1).
        # Turning, kt i0 is taken as the bearing/brush friction it stands for, opposing the
        # motion (the same as the thesis's form while motoring, and insensitive to PWM ripple)
        t_m = motor_torque(kt, i0, i)
        t_i0 = 0.0

        r_old = s[S_R]
        w_old = w
        i_old = i
        s[S_MODE] = mode
        loss = 0.0
        load_work = 0.0

        if mode == CAGED and s[S_STUCK_M] > 0.5 and t_m > t_st:
            mode = SEPARATE          # the drive runner leaves the relaxed spring's seat
            s[S_MODE] = SEPARATE
        if mode == LATCHED or mode == CAGED:
            # ================= runners as one body (latched, or pushed through the relaxed spring)
            offset = 0.0 if mode == LATCHED else s_load
            c = r_old - offset
            r_lo = max(kc[K_R_MIN], offset)
            r_hi = kc[K_R_MAX]
            if blocked:
                r_lo = r_old
                r_hi = r_old
            move = 0.0
            compress = False
            if s[S_STUCK_M] > 0.5:
                res_st_p = t_st + tr / eta * (gearbox_force(tables, c, 1.0) + fc_st)
                res_st_m = t_st + tr / eta * (gearbox_force(tables, c, -1.0) + fc_st)
                if t_m > res_st_p and r_old < r_hi:
                    move = 1.0
                elif -t_m > res_st_m and r_old > r_lo:
                    move = -1.0
                elif (mode == CAGED and r_old <= r_lo and -t_m > t_st + tr / eta * k_sp * x0):
                    compress = True      # the motor overcomes the preload against the P block
            else:
                move = s[S_DIR]
            if compress:
                mode = SPLIT
                s[S_MODE] = SPLIT
                s[S_VC] = 0.0
                s[S_STUCK_C] = 1.0
                s[S_STUCK_M] = 0.0
                s[S_DIR] = -1.0
            elif move == 0.0:
                _hold(s, stuck_a, stuck_b, i, v)
            else:
                t_i0 = _moving(s, move, kt, i0)
                f_gb = gearbox_force(tables, c, move)
                t_res = t_dy + tr / eta * (f_gb + fc_dy)
                _free_step(s, ad_c, bd_c, v, t_i0 + move * t_res)
                w = s[S_W]
                d_theta = (s[S_R] - r_old) / tr
                travel = move * d_theta            # rad, along the motion
                loss += (t_i0 * d_theta + t_dy * travel
                         + (1.0 / eta - 1.0) * tr * (f_gb + fc_dy) * travel
                         + beta * (w_old * w_old + w_old * w + w * w) / 3.0 * dt)
                if w * move <= 0.0 or abs(w) < kc[K_W_STOP]:
                    # near or through zero speed (3.3.1): moves on while the torque beats
                    # stiction in its direction, reverses if it beats it backwards, else sticks
                    t_m_new = motor_torque(kt, i0, s[S_I])
                    back = -move
                    res_fwd = t_st + tr / eta * (gearbox_force(tables, c, move) + fc_st)
                    res_back = t_st + tr / eta * (gearbox_force(tables, c, back) + fc_st)
                    if w * move > 0.0 and t_m_new * move > res_fwd:
                        pass
                    elif w * move < 0.0 and t_m_new * back > res_back:
                        s[S_DIR] = back
                    else:
                        loss += _stick(s, kc[K_J_COUPLED])
                r = s[S_R]
                if r > r_hi or r < r_lo:
                    s[S_R] = min(max(r, r_lo), r_hi)
                    loss += _stick(s, kc[K_J_COUPLED])
                dc = abs(s[S_R] - r_old)
                load_work = f_gb * dc
                loss += fc_dy * dc
                s[S_F_GB] = -move * f_gb
            if mode != SPLIT:
                s[S_C] = s[S_R] - offset
                s[S_VC] = tr * s[S_W]
                s[S_F_SP] = k_sp * (x0 + s_load) if mode == LATCHED else 0.0
                if mode == CAGED and s[S_W] > 0.0:
                    mode = SEPARATE      # reversed: the drive runner leaves the cable behind
                    s[S_MODE] = SEPARATE
                    s[S_STUCK_C] = 1.0
                    s[S_VC] = 0.0
                    s[S_F_GB] = 0.0

        elif mode == SPLIT or mode == SEPARATE:
            # ================= two bodies: spring compressed between them, or not touching
            c = s[S_C]
            f_sp = 0.0
            if mode == SPLIT:
                f_sp, _ = spring_force(k_sp, s_load, x0, s[S_R], c)
            s[S_F_SP] = f_sp
            # drive runner: the spring pushes it toward +r; below, the cable runner (latch side,
            # SPLIT) or the relaxed spring's seat (SEPARATE)
            seat = c if mode == SPLIT else c + s_load
            r_lo = max(kc[K_R_MIN], seat)
            r_hi = kc[K_R_MAX]
            move = 0.0
            if s[S_STUCK_M] > 0.5:
                if t_m + eta * tr * f_sp > t_st and s[S_R] < r_hi:
                    move = 1.0
                elif -t_m - tr * f_sp / eta > t_st and s[S_R] > r_lo:
                    move = -1.0
                elif mode == SEPARATE and s[S_R] <= seat and seat > kc[K_R_MIN]:
                    # on the relaxed spring's seat, pushing down
                    if blocked or c <= 0.0:
                        if -t_m > t_st + tr / eta * k_sp * x0:
                            mode = SPLIT             # overcomes the preload: compression starts
                            s[S_MODE] = SPLIT
                            s[S_STUCK_C] = 1.0
                            move = -1.0
                    elif -t_m > t_st + tr / eta * (fc_st + gearbox_force(tables, c, -1.0)):
                        mode = CAGED                 # pushes the cable runner toward P
                        s[S_MODE] = CAGED
                        s[S_DIR] = -1.0
            else:
                move = s[S_DIR]
            if mode == CAGED:
                pass                                 # moves as one body from the next substep
            elif move == 0.0:
                _hold(s, stuck_a, stuck_b, i, v)
            else:
                t_i0 = _moving(s, move, kt, i0)
                t_spring = eta * tr * f_sp if move > 0.0 else tr * f_sp / eta
                _free_step(s, ad_s, bd_s, v, t_i0 + move * t_dy - t_spring)
                w = s[S_W]
                d_theta = (s[S_R] - r_old) / tr
                # transmission loss: (1 - eta) of the spring power back-driving the motor,
                # (1/eta - 1) of it when the motor compresses the spring
                trans = (1.0 - eta) if move > 0.0 else (1.0 / eta - 1.0)
                loss += (t_i0 * d_theta + t_dy * move * d_theta + trans * tr * f_sp * move * d_theta
                         + beta * (w_old * w_old + w_old * w + w * w) / 3.0 * dt)
                if w * move <= 0.0 or abs(w) < kc[K_W_STOP]:
                    t_m_new = motor_torque(kt, i0, s[S_I])
                    drives_up = t_m_new + eta * tr * f_sp > t_st
                    drives_down = -t_m_new - tr * f_sp / eta > t_st
                    fwd = drives_up if move > 0.0 else drives_down
                    back = drives_down if move > 0.0 else drives_up
                    if w * move > 0.0 and fwd:
                        pass
                    elif w * move < 0.0 and back:
                        s[S_DIR] = -move
                    else:
                        loss += _stick(s, kc[K_J_SPLIT])
            # cable runner: spring toward P, the gearbox and its friction oppose its motion
            lw, lo = _cable_step(s, kc, tables, f_sp, dt, blocked)
            load_work += lw
            loss += lo
            c = s[S_C]
            r = s[S_R]
            seat = c if mode == SPLIT else c + s_load
            r_lo = max(kc[K_R_MIN], seat)
            if r > r_hi or (r < r_lo and (mode == SPLIT or r_lo == kc[K_R_MIN])):
                # screw end stop, or the cable runner the drive runner rests on
                s[S_R] = min(max(r, r_lo), r_hi)
                loss += _stick(s, kc[K_J_SPLIT])
            elif r < r_lo:
                # SEPARATE: the drive runner reaches the relaxed spring's seat moving down
                if blocked or c <= 0.0:
                    s[S_R] = r_lo
                    loss += _stick(s, kc[K_J_SPLIT])
                else:
                    ke = 0.5 * kc[K_J_SPLIT] * s[S_W] ** 2 + 0.5 * m_c * s[S_VC] ** 2
                    s[S_R] = r_lo
                    w_new = (kc[K_J_SPLIT] * s[S_W] + m_c * tr * s[S_VC]) / kc[K_J_COUPLED]
                    s[S_W] = w_new
                    s[S_VC] = tr * w_new
                    loss += ke - 0.5 * kc[K_J_COUPLED] * w_new * w_new
                    s[S_MODE] = CAGED
                    s[S_DIR] = -1.0
            if mode == SPLIT:
                gap = s[S_R] - s[S_C]
                if gap <= kc[K_CAPTURE_GAP] and magnet:
                    # fully compressed with the magnet powered: the latch catches
                    ke = 0.5 * kc[K_J_SPLIT] * s[S_W] ** 2 + 0.5 * m_c * s[S_VC] ** 2
                    s[S_R] = s[S_C]
                    w_new = (kc[K_J_SPLIT] * s[S_W] + m_c * tr * s[S_VC]) / kc[K_J_COUPLED]
                    s[S_W] = w_new
                    loss += ke - 0.5 * kc[K_J_COUPLED] * w_new * w_new
                    s[S_MODE] = LATCHED
                    s[S_REL_T] = 0.0
                    s[S_F_SP] = k_sp * (x0 + s_load)
                    if s[S_C] <= 0.0 and w_new < 0.0:
                        loss += 0.5 * kc[K_J_COUPLED] * w_new * w_new
                        s[S_W] = 0.0
                        s[S_STUCK_M] = 1.0
                elif gap >= s_load:
                    s[S_MODE] = SEPARATE     # spring back at its preload: the runners part
                    s[S_F_SP] = 0.0

        # -- coasting: the freewheel current stops at zero
        if not driven:
            if open_circuit or i_old * s[S_I] < 0.0:
                if open_circuit or abs(kt * s[S_W]) <= v_clamp:
                    s[S_I] = 0.0
        i_new = s[S_I]
        # -- energy book-keeping, each term on its own (the balance is checked by the tests)
        s[S_E_IN] += v * (i_old + i_new) * 0.5 * dt
        s[S_E_CU] += r_ohm * (i_old * i_old + i_old * i_new + i_new * i_new) / 3.0 * dt
        s[S_E_LOAD] += load_work
        s[S_E_LOSS] += loss
        v_sum += v
        if abs(i_new) > i_peak:
            i_peak = abs(i_new)
        s[S_T] = t + dt
    s[S_V_MEAN] = v_sum / n_sub
    s[S_I_PEAK] = i_peak


def new_state() -> np.ndarray:
    s = np.zeros(N_STATE)
    s[S_STUCK_M] = 1.0
    s[S_STUCK_C] = 1.0
    s[S_DIR] = 1.0
    s[S_MODE] = SEPARATE
    return s


@njit
def simulate(s, kc, u, tables, ad_c, bd_c, ad_s, bd_s, stuck_a, stuck_b, dt, n_sub, volts, out):
    """Run a whole voltage schedule (one value per control period, bridge enabled) in one call.

    ``out[k] = (t, cable, drive runner, current, speed)`` after period k. For benchmarks and
    open-loop studies: no Python between periods.
    """
    for k in range(volts.shape[0]):
        u[U_V_CMD] = volts[k]
        advance(s, kc, u, tables, ad_c, bd_c, ad_s, bd_s, stuck_a, stuck_b, dt, n_sub)
        out[k, 0] = s[S_T]
        out[k, 1] = s[S_C]
        out[k, 2] = s[S_R]
        out[k, 3] = s[S_I]
        out[k, 4] = s[S_W]


#: ``replay``'s winding: temperature (degC), ambient (degC), R_th (K/W), tau (s), R20 (ohm), alpha
#: (1/K), the reference temperature of R20 (degC), the R the matrices were made for (ohm), the
#: fraction R may move from it before they are made again; the first and the R move
W_T, W_AMBIENT, W_R_TH, W_TAU, W_R20, W_ALPHA, W_REF, W_R_DISC, W_R_FRAC = range(9)
N_WINDING = 9


@njit
def replay(s, kc, u, tables, ad_c, bd_c, ad_s, bd_s, stuck_a, stuck_b, dt, n_sub, inputs, out, start, winding):
    """Replay recorded inputs open loop (parameter identification: the model's answer to what
    a run commanded), in one call per discretisation.

    ``inputs[k] = (voltage, enable, supply, realign_m, realign_rad_s, realign_a)`` over period
    k. The last three (NaN: none) move the model, before the period and only while its runners
    are latched together, to a measured drive-runner position, motor speed and current
    (multiple shooting: each stretch between realignments then tells its own story, instead of
    inheriting the drift of the ones before, and a stick a period early stays a local error).
    The magnet is powered while the supply is above the bridge's undervoltage.
    ``out[k] = (drive runner, current)`` at the end of period k.

    The winding heats as in :meth:`parkact_plant.plant.Plant.step` (``thermal.WindingThermal``:
    ``C dT/dt = P_cu - (T - T_amb) / R_th``, exact over a period for its copper loss; ``R(T) =
    R20 (1 + alpha (T - 20))``): a 4 s excitation warms it by kelvins, and a model at the cold R
    fitted R's mean over the run, 0.3-0.9 % above R20. Starts at period ``start``; returns the
    period to go on from once ``R(T)`` has moved ``winding[W_R_FRAC]`` from the R the matrices were made for
    (``kc[K_R]`` then holds the new one: the caller re-discretises), or ``len(inputs)``.
    """
    v_under = kc[K_V_UNDER]
    tr = kc[K_TR]
    period = dt * n_sub
    decay = math.exp(-period / winding[W_TAU])
    for k in range(start, inputs.shape[0]):
        target = inputs[k, 3]
        if target == target and s[S_MODE] == LATCHED:
            d = target - s[S_R]
            s[S_R] += d
            s[S_C] += d
            w = inputs[k, 4]
            if w == w:
                s[S_W] = w
                s[S_VC] = w * tr
                if abs(w) >= kc[K_W_STOP]:
                    s[S_STUCK_M] = 0.0
                    s[S_DIR] = 1.0 if w > 0 else -1.0
            i_a = inputs[k, 5]
            if i_a == i_a:
                s[S_I] = i_a
        u[U_V_CMD] = inputs[k, 0]
        u[U_ENABLE] = inputs[k, 1]
        u[U_SUPPLY] = inputs[k, 2]
        u[U_MAGNET] = 1.0 if inputs[k, 2] > v_under else 0.0
        copper_before = s[S_E_CU]
        advance(s, kc, u, tables, ad_c, bd_c, ad_s, bd_s, stuck_a, stuck_b, dt, n_sub)
        out[k, 0] = s[S_R]
        out[k, 1] = s[S_I]
        steady = winding[W_AMBIENT] + (s[S_E_CU] - copper_before) / period * winding[W_R_TH]
        winding[W_T] = steady + (winding[W_T] - steady) * decay
        r_ohm = winding[W_R20] * (1.0 + winding[W_ALPHA] * (winding[W_T] - winding[W_REF]))
        if abs(r_ohm - winding[W_R_DISC]) > winding[W_R_FRAC] * winding[W_R_DISC]:
            kc[K_R] = r_ohm
            winding[W_R_DISC] = r_ohm
            return k + 1
    return inputs.shape[0]
