"""Parameter identification from recordings: simulation-error minimisation with the plant core.

The recorded commands (voltage, enable, supply) are replayed open loop through the model
(:meth:`parkact_plant.plant.Plant.replay`); the residuals are the measured drive-runner
position and current minus the model's, each divided by its sensor's noise (Gaussian noise
and the ADC's quantisation, from the parameters): a sample off by its own noise weighs 1.
Segment-aware: before each move from rest the model's runners are set where the sensor saw
them (``kernel.replay``), so every shift, spring loading or no-load move informs its own
parameters without inheriting the drift of the ones before.

``scipy.optimize.least_squares`` (trust-region reflective, bounds) fits the free parameters in
log space (each a factor on its base value; the current sensor's offset in amperes) from
several starts, the lowest cost kept: the base values, random points, R, L and kt from the
armature's equation (:func:`electrical_start`), and the base values fitted first with finer
differences (``basin_diff_step``), then on as the others. At the optimum, the covariance is ``s^2 (J^T J)^-1`` with ``s^2`` the residual
variance (Bard, *Nonlinear Parameter Estimation*, 1974, ch. 7); the 95 % interval is
``theta +- 1.96 sigma``. That alone was 3-10x too narrow (the true value inside it in 2 of 10
seeded cases): the realignment to noisy readings makes errors that run over a whole move. So
(``covariance: segments``) each standard deviation is at least the cluster-robust one over the
moves, and (``bootstrap: N``) the fit is repeated on N noisy copies of the recording made by
the model at the estimate, each refitted from starts off the estimate (the copy's truth: a refit
from there stays there), whose RMS departure joins the variance. Both spreads are estimated
from few samples (G - 1 degrees of freedom for G moves, N for N copies): with
``effective_dof: true`` the interval is ``theta +- k sigma`` with ``k`` Student's t quantile for
the Welch-Satterthwaite effective degrees of freedom of the combined variance (JCGM 100:2008,
*Guide to the Expression of Uncertainty in Measurement*, G.4), not 1.96. A parameter whose interval
spans more than ``unidentified_factor`` either way is one the recording does not excite:
reported as unidentified, kept at its base value, and the others refitted without it; what is
held so (unidentified, or not free) adds its prior uncertainty (``held_prior``) to the others'
intervals through their sensitivity to it (:func:`_consider_sd`). Pairs
correlated beyond ``max_correlation`` are named: the data cannot separate them.

Sources: the thesis identified R, L and the frictions by hand (chapter 5) and compared curves by
eye (chapter 7); this is the quantitative version of both.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import yaml

from parkact_common.config import config_path
from parkact_common.params_io import deep_merge, load_params
from parkact_plant.params import NODE_NAME, parse_plant_params
from parkact_plant.plant import Plant

from .run_data import RunData, RunDataError

#: what can be identified: name -> (parameter path in config/plant.yaml, "log" | "linear", linear scale)
PARAMETERS = {
    "R": ("motor.resistance_ohm", "log", None),
    "L": ("motor.inductance_h", "log", None),
    "kt": ("motor.torque_constant_nm_per_a", "log", None),
    "J": ("motor.inertia_kg_m2", "log", None),
    "beta": ("motor.viscous_nm_s_per_rad", "log", None),
    "i0": ("motor.no_load_current_a", "log", None),
    "friction_static": ("runners.friction_static_nm", "log", None),
    "friction_dynamic": ("runners.friction_dynamic_nm", "log", None),
    "cable_friction_static": ("runners.cable_friction_static_n", "log", None),
    "cable_friction_dynamic": ("runners.cable_friction_dynamic_n", "log", None),
    "F0": ("spring.preload_m", "log", None),
    "gearbox_scale": ("load.gearbox_scale", "log", None),
    "current_offset": ("current_sensor.offset_a", "linear", 0.1),
}


def load_settings() -> dict:
    return yaml.safe_load(config_path("identify.yaml").read_text())


def _get(raw: dict, path: str):
    node = raw
    for key in path.split("."):
        node = node[key]
    return node


def _set(raw: dict, path: str, value) -> None:
    keys = path.split(".")
    node = raw
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value


def realign_targets(run: RunData, settings: dict, ratio_m_per_rad: float, current_gain: float) -> np.ndarray:
    """Per period, the ``(position, speed, current)`` to move the model to before it (NaN: leave
    it), from the measurements: at the first driven period after ``rest_periods`` undriven ones,
    the position (the mean of the last ten samples; at rest); and every ``shoot_every_periods``
    within a drive, position, speed (a centred difference over ``2 speed_half_periods``) and
    current (multiple shooting, see ``kernel.replay``)."""
    n = len(run)
    out = np.full((n, 3), np.nan)
    driven = run.driven
    rest = int(settings["rest_periods"])
    every = int(settings["shoot_every_periods"])
    h = int(settings["speed_half_periods"])
    pos, cur, dt = run.position_m, run.current_a, run.period_s
    idle = 0
    since = 0
    for k in range(n):
        if driven[k]:
            if idle >= rest and k >= 10:
                out[k, 0] = float(np.mean(pos[k - 10:k]))
                since = 0
            elif every > 0 and since >= every and k - 1 - h >= 0 and k - 1 + h < n and driven[k - 1 - h:k + h].all():
                speed = (pos[k - 1 + h] - pos[k - 1 - h]) / (2 * h * dt) / ratio_m_per_rad if h > 0 else np.nan
                out[k] = (pos[k - 1], speed, cur[k - 1] / current_gain)
                since = 0
            idle = 0
            since += 1
        else:
            idle += 1
    return out


def _centred_median(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    h = n // 2
    padded = np.pad(x, h, mode="edge")
    return np.median(np.lib.stride_tricks.sliding_window_view(padded, 2 * h + 1), axis=1)


class Model:
    """The plant core with a base parameter set, replaying one run for a parameter vector."""

    def __init__(self, run: RunData, base_raw: dict, settings: dict):
        self.run = run
        self.base_raw = base_raw
        p = parse_plant_params(base_raw)
        self.nominal_supply_v = p.bridge.supply_voltage_v
        supply = np.where(np.isfinite(run.supply_v), run.supply_v, self.nominal_supply_v)
        # the supply as the bridge saw it: the sensor's noise taken out (a centred median keeps
        # a loss or a dip where it was), or a full-voltage move would be clipped at random
        supply = _centred_median(supply, int(settings["supply_median_periods"]))
        self.inputs = np.column_stack([run.voltage_v, run.enable.astype(float), supply,
                                       realign_targets(run, settings, p.transmission.ratio_m_per_rad,
                                                       1.0 + p.current_sensor.gain_error)])
        # where the runners start: latched at P (a loaded spring) or relaxed on the seat
        r0 = float(np.mean(run.position_m[:5]))
        s_load = p.spring.loading_stroke_m
        loaded = r0 < 0.5 * s_load
        cable0 = min(max(r0 if loaded else r0 - s_load, 0.0), p.not_p_position_m)
        self.initial = {"spring_loaded": bool(loaded), "cable_position_m": cable0}
        # each move from rest (where the model is set from the sensor) opens a segment that runs
        # to the next one: the clusters of the covariance's robust estimate
        starts = np.isfinite(self.inputs[:, 3]) & ~np.isfinite(self.inputs[:, 4])
        self.segments = np.cumsum(starts)
        ps, cs = p.position_sensor, p.current_sensor
        q_pos = ps.stroke_m / (2 ** ps.adc_bits - 1)
        q_cur = cs.adc_reference_v / (2 ** cs.adc_bits - 1) / cs.sensitivity_v_per_a
        self.sigma_pos = math.sqrt(ps.noise_std_m ** 2 + q_pos ** 2 / 12.0)
        self.sigma_cur = math.sqrt(cs.noise_std_a ** 2 + q_cur ** 2 / 12.0)
        self._sensors = ((ps.noise_std_m, q_pos), (cs.noise_std_a, q_cur))

    def raw_for(self, values: dict[str, float]) -> dict:
        raw = copy.deepcopy(self.base_raw)
        for name, value in values.items():
            _set(raw, PARAMETERS[name][0], float(value))
        # the model requires dynamic <= static friction (3.3.1): a trial beyond is held at it
        for dyn, sta in (("runners.friction_dynamic_nm", "runners.friction_static_nm"),
                         ("runners.cable_friction_dynamic_n", "runners.cable_friction_static_n")):
            if _get(raw, dyn) > _get(raw, sta):
                _set(raw, dyn, _get(raw, sta))
        raw["initial"] = dict(raw.get("initial", {}), **self.initial)
        return raw

    def simulate(self, values: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """The model's sensor readings (noise-free, the sensors' gain and offset applied)."""
        p = parse_plant_params(self.raw_for(values))
        plant = Plant(p, "averaged")
        out = plant.replay(self.run.period_s, self.inputs)
        cs = p.current_sensor
        return out[:, 0], out[:, 1] * (1.0 + cs.gain_error) + cs.offset_a

    def synthetic(self, values: dict[str, float], rng: np.random.Generator) -> RunData:
        """This run's commands with the readings the model gives for ``values`` (set where the
        recording set it), the sensors' noise and quantisation added: a recording whose truth
        is ``values``, for the bootstrap."""
        pos, cur = self.simulate(values)
        (n_pos, q_pos), (n_cur, q_cur) = self._sensors
        noisy = [np.round((x + rng.normal(0.0, n, len(x))) / q) * q for x, (n, q) in ((pos, (n_pos, q_pos)),
                                                                                       (cur, (n_cur, q_cur)))]
        return replace(self.run, position_m=noisy[0], current_a=noisy[1], source=f"{self.run.source} (bootstrap)")

    def residuals(self, values: dict[str, float]) -> np.ndarray:
        pos, cur = self.simulate(values)
        return np.concatenate([(pos - self.run.position_m) / self.sigma_pos,
                               (cur - self.run.current_a) / self.sigma_cur])


def electrical_start(models: list["Model"]) -> dict[str, float] | None:
    """R, L and kt (= k_e) from the armature's equation alone, by linear least squares: a start
    for the simulation-error fit in the basin of the true values.

    Over a driven period ``k`` of length ``T`` with the voltage ``u_k`` held and the speed
    ``w_k`` (the drive runner's mean speed over it, from the position) nearly constant,
    ``L di/dt = u - R i - k_e w`` integrates exactly to
    ``i_k = a i_{k-1} + (1 - a)/R (u_k - k_e w_k)``, ``a = exp(-R T / L)``: linear in
    ``(a, b = (1 - a)/R, c = (1 - a) k_e / R)`` (an ARX equation-error estimate; Ljung, *System
    Identification*, 1999, 7.3; the current sensor's offset taken as a constant). Its errors are
    about 1 % on R and kt (the winding warms over the run; the position's quantisation in the
    speed) and up to 2x on L (``tau = L/R`` is a fraction of a period), where the fit from the
    base values can land 5-30 % off in another basin of the rugged cost. None where the
    regression is degenerate (``a`` outside (0, 1), a non-positive ``b``)."""
    rows, rhs = [], []
    for m in models:
        run, p = m.run, parse_plant_params(m.base_raw)
        i = run.current_a / (1.0 + p.current_sensor.gain_error)
        u = np.clip(run.voltage_v, -m.inputs[:, 2], m.inputs[:, 2])     # the bridge gives at most its supply
        w = np.diff(run.position_m, prepend=run.position_m[0]) / run.period_s / p.transmission.ratio_m_per_rad
        k = np.arange(1, len(run))
        k = k[run.enable[k] & run.enable[k - 1]]
        rows.append(np.column_stack([i[k - 1], u[k], w[k], np.ones(len(k))]))
        rhs.append(i[k])
    a_mat = np.concatenate(rows)
    if len(a_mat) < 10:
        return None
    (a, b, c, _), *_ = np.linalg.lstsq(a_mat, np.concatenate(rhs), rcond=None)
    if not (0.0 < a < 1.0 and b > 0.0):
        return None
    r_ohm = (1.0 - a) / b
    return {"R": r_ohm, "L": -r_ohm * models[0].run.period_s / math.log(a), "kt": -c / b}


def nrmse(sim: np.ndarray, meas: np.ndarray) -> float:
    """RMS error over the measured signal's range (0: exact)."""
    span = float(np.ptp(meas))
    return float(np.sqrt(np.mean((sim - meas) ** 2)) / span) if span > 0 else float("nan")


@dataclass
class Estimate:
    name: str
    path: str
    base: float
    value: float
    ci95: tuple[float, float] | None
    identified: bool
    note: str = ""
    coverage_factor: float = 1.96     # the interval's half-width in standard deviations


@dataclass
class Result:
    estimates: list[Estimate]
    correlation: dict[str, dict[str, float]]
    warnings: list[str]
    nrmse_before: dict[str, float]
    nrmse_after: dict[str, float]
    cost_before: float
    cost_after: float
    evaluations: int
    seconds: float
    runs: list[str] = field(default_factory=list)

    def values(self) -> dict[str, float]:
        return {e.name: e.value for e in self.estimates if e.identified}

    def preset(self) -> dict:
        """A parameter file ``--params`` takes: the identified values only."""
        params: dict = {}
        for e in self.estimates:
            if e.identified:
                _set(params, e.path, float(e.value))
        return {NODE_NAME: {"ros__parameters": params}}

    def as_json(self) -> dict:
        return {"estimates": [e.__dict__ for e in self.estimates], "correlation": self.correlation,
                "warnings": self.warnings, "nrmse_before": self.nrmse_before, "nrmse_after": self.nrmse_after,
                "cost_before": self.cost_before, "cost_after": self.cost_after, "evaluations": self.evaluations,
                "identify_s": self.seconds, "runs": self.runs}


def base_params(files=()) -> dict:
    return load_params([config_path("plant.yaml"), *files], NODE_NAME)


def _theta_to_values(theta, free, base):
    out = {}
    for x, name in zip(theta, free):
        kind, scale = PARAMETERS[name][1], PARAMETERS[name][2]
        out[name] = base[name] * math.exp(x) if kind == "log" else base[name] + x * scale
    return out


def _cluster_sd(fit, keep: np.ndarray, clusters: np.ndarray) -> tuple[np.ndarray, int] | None:
    """Standard deviations from the cluster-robust (sandwich) covariance
    ``B^-1 (G/(G-1) sum_g s_g s_g^T) B^-1``, ``B = J^T J``, ``s_g = J_g^T r_g`` over the
    residuals' clusters ``g`` (Cameron & Miller, *A Practitioner's Guide to Cluster-Robust
    Inference*, 2015): errors correlated within a cluster however they are, independent between.
    Returns them with the number of clusters G (the estimate has G - 1 degrees of freedom); None
    for a single cluster: it tells nothing of the spread between them."""
    jac = np.asarray(fit.jac)[:, keep]
    r = np.asarray(fit.fun)
    labels, inv = np.unique(clusters, return_inverse=True)
    g = len(labels)
    if g < 2:
        return None
    scores = np.zeros((g, jac.shape[1]))
    np.add.at(scores, inv, jac * r[:, None])
    b_inv = np.linalg.pinv(jac.T @ jac)
    meat = g / (g - 1) * scores.T @ scores
    return np.sqrt(np.maximum(np.diag(b_inv @ meat @ b_inv), 0.0)), g


def _covariance(fit, n_free: int, clusters: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``s^2 (J^T J)^-1`` at the optimum, its standard deviations and their degrees of freedom
    (the residuals' n - p; G - 1 where the cluster-robust one over G moves is the larger); a
    parameter the residuals do not move (a zero column: flat under the step) has an infinite
    standard deviation, not a zero one."""
    jac = np.asarray(fit.jac)
    dof = max(1, len(fit.fun) - n_free)
    # residuals that are not white (a model error runs over many samples) carry fewer
    # independent samples than they count: widen by (1 + rho) / (1 - rho), rho their lag-1
    # autocorrelation (an AR(1) residual's effective sample size; Ljung, System Identification, 1999, 16.7)
    inflation = 1.0
    for half in np.split(np.asarray(fit.fun), 2):          # position, then current
        if len(half) > 2 and np.std(half) > 0:
            rho = float(np.clip(np.corrcoef(half[:-1], half[1:])[0, 1], 0.0, 0.99))
            inflation = max(inflation, (1.0 + rho) / (1.0 - rho))
    norms = np.linalg.norm(jac, axis=0)
    flat = norms <= 1e-9 * max(float(norms.max()), 1e-300)
    cov = np.zeros((n_free, n_free))
    keep = ~flat
    if keep.any():
        sub = jac[:, keep]
        cov[np.ix_(keep, keep)] = inflation * 2.0 * fit.cost / dof * np.linalg.pinv(sub.T @ sub)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    dof_by = np.full(n_free, float(dof))
    if clusters is not None and keep.any():
        # the larger of the two: the model-based one, and the robust one over the segments
        # (the realignment's errors run over a whole move; see the module's docstring)
        found = _cluster_sd(fit, keep, clusters)
        if found is not None:
            robust, g = found
            widen = np.ones(n_free)
            widen[keep] = np.maximum(1.0, np.divide(robust, sd[keep], out=np.ones_like(robust), where=sd[keep] > 0))
            cov = cov * np.outer(widen, widen)
            sd = sd * widen
            dof_by[widen > 1.0] = g - 1
    sd[flat] = np.inf
    return cov, sd, dof_by


def coverage_factor(dof: np.ndarray, settings: dict) -> np.ndarray:
    """The 95 % interval's half-width over its standard deviation: Student's t quantile for
    ``dof`` degrees of freedom (``effective_dof: true``), else the normal 1.96."""
    from scipy.stats import t
    dof = np.asarray(dof, dtype=float)
    if not settings.get("effective_dof", False):
        return np.full(dof.shape, 1.96)
    return np.where(np.isfinite(dof) & (dof >= 1.0), t.ppf(0.975, np.maximum(dof, 1.0)), 1.96)


def welch_satterthwaite(sds: list[np.ndarray], dofs: list[np.ndarray]) -> np.ndarray:
    """The effective degrees of freedom of ``sqrt(sum sd_i^2)``: ``(sum sd_i^2)^2 / sum sd_i^4 / nu_i``
    (JCGM 100:2008, G.4.1)."""
    total = sum(np.square(sd) for sd in sds)
    denom = sum(np.power(sd, 4) / np.maximum(nu, 1e-12) for sd, nu in zip(sds, dofs))
    return np.divide(np.square(total), denom, out=np.full(np.shape(total), np.inf), where=denom > 0)


def _too_wide(names, sd, settings) -> list[str]:
    """The parameters that are unidentified (see the module's docstring): 1.96 standard
    deviations span more than ``unidentified_factor``. (Not the small-sample interval: wider, it
    dropped more parameters, and fixing them at base values biased the others: in 10 seeded
    cases the true R fell inside its interval 5 times instead of 8.)"""
    wide = math.log(float(settings["unidentified_factor"]))
    drop = []
    for k, n in enumerate(names):
        half = 1.96 * sd[k] * (1.0 if PARAMETERS[n][1] == "log" else PARAMETERS[n][2])
        limit = wide if PARAMETERS[n][1] == "log" else float(settings["unidentified_offset_a"])
        if not half < limit:
            drop.append(n)
    return drop


def _bootstrap_rms(models, base_raw, settings, best, names, base, bounds, rng, evaluations) -> np.ndarray | None:
    """RMS over ``settings["bootstrap"]`` synthetic recordings (:meth:`Model.synthetic` at the
    estimate) of the refitted estimate's departure from it, per free parameter (log space, or
    the linear scale): the parametric bootstrap of the whole estimator (Efron & Tibshirani,
    *An Introduction to the Bootstrap*, 1993, ch. 6). It measures what the noise does to the fit
    through the realignment to noisy readings, which the Jacobian's covariance does not see."""
    from scipy.optimize import least_squares
    n_boot = int(settings.get("bootstrap", 0))
    if n_boot <= 0:
        return None
    values = _theta_to_values(best.x, names, base)
    lo, hi = bounds
    jitter = float(settings.get("bootstrap_start_jitter", 0.0))
    jittered = np.array([1.0 if PARAMETERS[n][1] == "log" else 0.0 for n in names])
    dev = []
    for _ in range(n_boot):
        synth = [Model(m.synthetic(values, rng), base_raw, settings) for m in models]

        def f(theta, synth=synth):
            evaluations[0] += 1
            v = _theta_to_values(theta, names, base)
            return np.concatenate([m.residuals(v) for m in synth])
        # as the estimator does: several starts, the lowest cost kept, none of them the copy's own
        # truth. The cost is rugged at the 0.1 % scale (a stick or an impact a period earlier), and
        # where a fit stops depends on where it started: refitted from the estimate, which is the
        # copy's truth, the fit stays there, and the spread came out 2-5x too small (R +-0.01 % in
        # one hidden plant 0.21 % off). So each copy starts ``bootstrap_starts`` times off the
        # estimate by up to ``bootstrap_start_jitter`` (log), as the estimator starts off the truth.
        # 0.03: the true R, F0, J inside their intervals in 9, 9, 9 of 10 hidden plants (with the
        # estimate as one of the starts: 7, 7, 9); 0.1: 10 of 10, at intervals 5-50x the errors
        # (R +-0.6-2.3 %), and L came out unidentified in two
        if jitter > 0.0:
            starts = [best.x + rng.uniform(-jitter, jitter, len(names)) * jittered
                      for _ in range(max(1, int(settings.get("bootstrap_starts", 1))))]
        else:
            starts = [best.x]
        fit = min((least_squares(f, np.clip(x0, lo, hi), bounds=(lo, hi), method="trf",
                                 diff_step=float(settings["diff_step"]), x_scale=1.0,
                                 max_nfev=int(settings["max_nfev"])) for x0 in starts), key=lambda r: r.cost)
        dev.append(fit.x - best.x)
    return np.sqrt(np.mean(np.square(dev), axis=0))


def _widened(cov: np.ndarray, sd: np.ndarray, total_sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``cov`` and ``sd`` scaled so that each standard deviation becomes ``total_sd`` (where
    ``sd`` is positive and ``total_sd`` finite; elsewhere left as they are)."""
    widen = np.where(np.isfinite(total_sd) & (sd > 0), total_sd / np.where(sd > 0, sd, 1.0), 1.0)
    return cov * np.outer(widen, widen), sd * widen


def _consider_sd(residuals_of, best, names, held, base, settings) -> np.ndarray:
    """Per free parameter, the standard deviation the held ones (unidentified, kept at their
    base values) give it: ``sqrt(diag(S P_c S^T))``, ``S = -(J^T J)^-1 J^T J_c`` the estimate's
    sensitivity to them (``J_c`` their residuals' Jacobian, central differences at the estimate)
    and ``P_c`` their prior variance (``held_prior``: a relative half-range ``h`` of what is known
    of each before the fit, as a uniform on the factor: ``sigma = h / sqrt 3`` on its log). The
    consider covariance (Schmidt; Tapley, Schutz & Born, *Statistical Orbit Determination*,
    2004, 6.3): a held value off its truth moves the others, which the noise's covariance does
    not see. Zero for a parameter no prior is given for."""
    prior = settings["held_prior"]
    step = float(settings["diff_step"])
    values = _theta_to_values(best.x, names, base)
    jac = np.asarray(best.jac)
    gram_inv = np.linalg.pinv(jac.T @ jac)
    var = np.zeros(len(names))
    for n in held:
        if n not in prior:
            continue
        sigma = float(prior[n]) / math.sqrt(3.0)
        if PARAMETERS[n][1] == "log":
            up, down = base[n] * math.exp(step), base[n] * math.exp(-step)
        else:
            sigma /= PARAMETERS[n][2]
            up, down = base[n] + step * PARAMETERS[n][2], base[n] - step * PARAMETERS[n][2]
        j_c = (residuals_of({**values, n: up}) - residuals_of({**values, n: down})) / (2.0 * step)
        var += np.square(-gram_inv @ (jac.T @ j_c)) * sigma ** 2
    return np.sqrt(var)


def _signal_nrmse(models, values) -> dict[str, float]:
    pos_sim, pos_meas, cur_sim, cur_meas = [], [], [], []
    for m in models:
        p, c = m.simulate(values)
        pos_sim.append(p), cur_sim.append(c), pos_meas.append(m.run.position_m), cur_meas.append(m.run.current_a)
    return {"position": nrmse(np.concatenate(pos_sim), np.concatenate(pos_meas)),
            "current": nrmse(np.concatenate(cur_sim), np.concatenate(cur_meas))}


def identify(runs: list[RunData], base_raw: dict | None = None, free: list[str] | None = None,
             settings: dict | None = None, seed: int = 0) -> Result:
    """Fit ``free`` (default: every name of :data:`PARAMETERS`) to ``runs``; see the module's docstring."""
    from scipy.optimize import least_squares
    t0 = time.perf_counter()
    settings = settings or load_settings()
    base_raw = base_raw or base_params()
    free = list(free or settings["free"])
    unknown = [n for n in free if n not in PARAMETERS]
    if unknown:
        raise RunDataError(f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
                           f"known: {', '.join(PARAMETERS)}")
    for run in runs:
        why = run.excitation()
        if why:
            raise RunDataError(f"{run.source}: {why}: nothing to identify")
    models = [Model(run, base_raw, settings) for run in runs]
    clusters = None
    if settings.get("covariance", "ar1") == "segments":
        offset, parts = 0, []
        for m in models:
            parts.append(np.concatenate([m.segments, m.segments]) + offset)
            offset += int(m.segments.max()) + 1
        clusters = np.concatenate(parts)
    base = {n: float(_get(base_raw, PARAMETERS[n][0])) for n in PARAMETERS}
    for n in free:
        if PARAMETERS[n][1] == "log" and not base[n] > 0:
            raise RunDataError(f"base value of {n} ({PARAMETERS[n][0]}) is {base[n]}: a factor on it cannot move it")
    evaluations = [0]

    def residuals_of(values):
        evaluations[0] += 1
        return np.concatenate([m.residuals(values) for m in models])

    def fun(theta, names):
        return residuals_of(_theta_to_values(theta, names, base))

    factors = {n: float(settings.get("max_factor_of", {}).get(n, settings["max_factor"])) for n in PARAMETERS}
    off_a = float(settings["max_offset_a"]) / PARAMETERS["current_offset"][2]
    cost_before = 0.5 * float(np.sum(fun(np.zeros(len(free)), free) ** 2))
    rng = np.random.default_rng(seed)
    names = list(free)
    unidentified: dict[str, str] = {}
    warnings: list[str] = []
    best = None
    warm = None

    def bounds_for(names):
        lo = np.array([-math.log(factors[n]) if PARAMETERS[n][1] == "log" else -off_a for n in names])
        return lo, -lo

    for _round in range(len(free)):
        lo, hi = bounds_for(names)
        fits = []
        if warm is None:        # several starts once; after a parameter is dropped, on from the optimum
            starts = [np.zeros(len(names))] + [rng.uniform(0.5 * lo, 0.5 * hi)
                                               for _ in range(int(settings["starts"]) - 1)]
            electrical = electrical_start(models) if settings.get("electrical_start", False) else None
            if electrical:
                x0 = np.zeros(len(names))
                for n, v in electrical.items():
                    if n in names and v > 0.0:
                        x0[names.index(n)] = math.log(v / base[n])
                starts.append(np.clip(x0, lo, hi))
        else:
            starts = [np.clip(warm, lo, hi)]
        for x0 in starts:
            fits.append(least_squares(fun, x0, bounds=(lo, hi), args=(names,), method="trf",
                                      diff_step=float(settings["diff_step"]), x_scale=1.0,
                                      max_nfev=int(settings["max_nfev"])))
        basin_step = float(settings.get("basin_diff_step", 0.0))
        if basin_step > 0.0 and warm is None:
            # the base values again, with finer differences first: the 5 % steps' gradient led one
            # hidden plant's fit, on one machine's arithmetic, into a basin 6x the true cost
            # (R 7 % high, F0 and J 9 % low); finer steps found the true one; then on as the others
            coarse = least_squares(fun, np.zeros(len(names)), bounds=(lo, hi), args=(names,), method="trf",
                                   diff_step=basin_step, x_scale=1.0, max_nfev=int(settings["max_nfev"]))
            fits.append(least_squares(fun, coarse.x, bounds=(lo, hi), args=(names,), method="trf",
                                      diff_step=float(settings["diff_step"]), x_scale=1.0,
                                      max_nfev=int(settings["max_nfev"])))
        best = min(fits, key=lambda r: r.cost)
        cov, sd, dof = _covariance(best, len(names), clusters)
        # a pair the data cannot separate at all: the less determined one goes first
        d_ = np.where((sd > 0) & np.isfinite(sd), sd, 1.0)
        rho = cov / np.outer(d_, d_)
        np.fill_diagonal(rho, 0.0)
        i, j = np.unravel_index(int(np.argmax(np.abs(rho))), rho.shape) if len(names) > 1 else (0, 0)
        if len(names) > 1 and abs(rho[i, j]) > float(settings["inseparable_correlation"]):
            worst = names[i] if sd[i] >= sd[j] else names[j]
            other = names[j] if worst == names[i] else names[i]
            unidentified[worst] = (f"not separable from {other} in this recording (correlation {rho[i, j]:+.3f}): "
                                   f"kept at its base value")
            warm = np.delete(best.x, names.index(worst))
            names.remove(worst)
            continue
        drop = _too_wide(names, sd, settings)
        if not drop:
            break
        # drop the least determined first: its freedom may be what blurs the others
        worst = max(drop, key=lambda n: sd[names.index(n)])
        unidentified[worst] = "the recording does not excite it (its 95 % interval spans more than " \
                              f"x{float(settings['unidentified_factor']):g})" if PARAMETERS[worst][1] == "log" else \
                              "the recording does not determine it"
        warm = np.delete(best.x, names.index(worst))
        names.remove(worst)
        if not names:
            break
    k_factor = np.zeros(0)
    while names:
        cov, sd, dof = _covariance(best, len(names), clusters)
        sd_noise = sd
        boot = _bootstrap_rms(models, base_raw, settings, best, names, base, bounds_for(names), rng, evaluations)
        if boot is None:
            k_factor = coverage_factor(dof, settings)
            break
        # the method's own error at the estimate (bias and spread, the realignment's
        # included) beside the noise's: the interval covers both
        k_factor = coverage_factor(welch_satterthwaite([sd, boot], [dof, np.full(len(names), float(
            settings["bootstrap"]))]), settings)
        cov, sd = _widened(cov, sd, np.sqrt(sd ** 2 + boot ** 2))
        drop = _too_wide(names, sd, settings)
        if not drop:
            break
        # a parameter only the bootstrap shows undetermined (the viscous term against the Coulomb
        # friction, from full-voltage moves): kept at its base, the others refitted without it
        worst = max(drop, key=lambda n: sd[names.index(n)])
        unidentified[worst] = ("the recording does not determine it (refitted from noisy copies of itself, "
                               f"its 95 % interval spans more than x{float(settings['unidentified_factor']):g})")
        x0 = np.delete(best.x, names.index(worst))
        names.remove(worst)
        if not names:
            break
        lo, hi = bounds_for(names)
        best = least_squares(fun, np.clip(x0, lo, hi), bounds=(lo, hi), args=(names,), method="trf",
                             diff_step=float(settings["diff_step"]), x_scale=1.0, max_nfev=int(settings["max_nfev"]))
    # every parameter not fitted that a prior is given for: left unidentified, or not free at all
    held = [n for n in PARAMETERS if n not in names and n in settings.get("held_prior", {})]
    if names and held:
        consider = _consider_sd(residuals_of, best, names, held, base, settings)
        parts, dofs = [sd_noise, consider], [dof, np.full(len(names), np.inf)]
        if boot is not None:
            parts.append(boot)
            dofs.append(np.full(len(names), float(settings["bootstrap"])))
        k_factor = coverage_factor(welch_satterthwaite(parts, dofs), settings)
        cov, sd = _widened(cov, sd, np.sqrt(sd ** 2 + consider ** 2))
    values = _theta_to_values(best.x, names, base) if names else {}
    estimates, corr = [], {}
    sd_by, k_by = {}, {}
    if names:
        sd_by, k_by = dict(zip(names, sd)), dict(zip(names, k_factor))
        d = np.where((sd > 0) & np.isfinite(sd), sd, 1.0)
        rho = cov / np.outer(d, d)
        corr = {a: {b: float(rho[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}
        limit = float(settings["max_correlation"])
        for i, a in enumerate(names):
            for j in range(i + 1, len(names)):
                if abs(rho[i, j]) > limit:
                    warnings.append(f"{a} and {names[j]} are correlated {rho[i, j]:+.2f}: the recording cannot "
                                    "separate them (another experiment can: see config/scenarios/identify.yaml)")
    for n in free:
        path = PARAMETERS[n][0]
        if n in values:
            x, s, k = (best.x[names.index(n)], sd_by[n], float(k_by[n]))
            if PARAMETERS[n][1] == "log":
                ci = (base[n] * math.exp(x - k * s), base[n] * math.exp(x + k * s))
            else:
                scale = PARAMETERS[n][2]
                ci = (values[n] - k * s * scale, values[n] + k * s * scale)
            estimates.append(Estimate(n, path, base[n], values[n], ci, True, coverage_factor=k))
        else:
            estimates.append(Estimate(n, path, base[n], base[n], None, False, unidentified.get(n, "")))
    return Result(estimates, corr, warnings, _signal_nrmse(models, {}), _signal_nrmse(models, values),
                  cost_before, float(best.cost) if best is not None else cost_before, evaluations[0],
                  time.perf_counter() - t0, [r.source for r in runs])


def merged_preset(base_files, result: Result) -> dict:
    """The base parameter files with the identified values over them (what ``validate`` uses)."""
    return deep_merge(base_params(base_files), result.preset()[NODE_NAME]["ros__parameters"])
