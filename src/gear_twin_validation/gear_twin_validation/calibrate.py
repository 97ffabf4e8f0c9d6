"""Model updating: fit named rig parameters to the TE features of measured bags.

The search (docs/calibration.md):

1. every bag gives its features (`calibrate_features`): H1..H10 at constant speed, order
   tracks and resonances in a run-up;
2. the frequency-domain surrogate (`gear_twin_sim.calibration.surrogate`) predicts them for a
   parameter set; residuals are log(predicted / measured) divided by a measurement scatter
   (amplitudes 10 %, resonance frequencies 1 %, damping ratios 15 %);
3. a bounded least-squares search (``scipy.optimize.least_squares``) in the logarithm of the
   parameters;
   started from the best point of a coarse search over the bounds (the cost is multi-modal);
4. the time-domain model (one short simulation per measured operating point, the run-up's
   profile in full) is run at the estimate and its features replace the surrogate's bias: the
   search is repeated with the surrogate corrected by (full - surrogate) at the last estimate
   (``iterations`` times), and a last full-model run is the check reported as ``after``
   (``before``: the same at the start rig).

The 95 % intervals come from the Jacobian at the solution, J^T J scaled by the residual
variance; the correlation matrix names the parameters TE cannot tell apart.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gear_twin_validation.calibrate_features import (
    HARMONIC_COUNT,
    HARMONIC_FLOOR,
    BagFeatures,
    CalibrationError,
    bag_features,
    check_same_pair,
    describe_pair,
    pair_key,
    te_harmonics_um,
)

SIGMA_AMPLITUDE = 0.10   # log scatter of a measured harmonic amplitude
SIGMA_FREQUENCY = 0.01   # log scatter of a resonance frequency
SIGMA_DAMPING = 0.15     # log scatter of a half-power damping ratio
TRACK_FLOOR = 0.05       # order-track points below this fraction of their track's peak: out
PEAK_SEARCH = 0.25       # a predicted resonance is looked for within +-25 % of a measured one
CHECK_SETTLE_S = 0.1
CHECK_HUNTING_PERIODS = 2
CORRELATED = 0.9         # |correlation| above which two parameters are not told apart
BOUND_TOLERANCE = 1e-3   # relative distance to a bound reported as at_bound
START_GRID = 7           # coarse-search points per free parameter (one or two free)
UNIDENTIFIED = 1e-6      # Jacobian column norm (of the largest) below which: not identified
CONVERGED_CHANGE = 0.05  # |change in the last correction pass| above which: not converged


@dataclass(frozen=True)
class FreeParameter:
    """A parameter to estimate with its search interval."""

    name: str
    lo: float
    hi: float


def parse_free(text: str) -> FreeParameter:
    """Parse ``NAME`` or ``NAME=LO:HI`` (``--free``).

    Raises:
        CalibrationError: unknown name, bad numbers or an empty interval.
    """
    from gear_twin_sim.calibration.parameters import PARAMETERS

    name, sep, bounds = text.partition('=')
    name = name.strip()
    if name not in PARAMETERS:
        raise CalibrationError(f'--free {text}: unknown parameter {name!r}; known: '
                               f'{", ".join(PARAMETERS)}')
    lo, hi = PARAMETERS[name].default_bounds
    if sep:
        a, colon, b = bounds.partition(':')
        try:
            lo, hi = float(a), float(b)
        except ValueError:
            raise CalibrationError(f'--free {text}: expected NAME=LO:HI with numbers') from None
        if not colon:
            raise CalibrationError(f'--free {text}: expected NAME=LO:HI')
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise CalibrationError(f'--free {text}: need 0 < LO < HI, got {lo:g}:{hi:g}')
    low, high = PARAMETERS[name].valid_range
    if lo < low or hi > high or (name == 'modal_damping' and hi >= high):
        raise CalibrationError(f'--free {text}: the bounds of {name} must lie in '
                               f'{low:g}..{high:g}, got {lo:g}:{hi:g}')
    return FreeParameter(name, lo, hi)


#: A factor parameter with a bounded valid range, and the value the rig file already has of it
#: (the factor multiplies it, so the product must stay inside the range).
RIG_VALUE = {'mesh_stiffness_scale': lambda rig: float(rig.mesh_stiffness_scale)}


def check_bounds_on_rig(free: list[FreeParameter], rig: object, rig_name: str) -> None:
    """Refuse a factor interval that would take the start rig's value out of its valid range.

    Raises:
        CalibrationError: naming the rig's value and the widest interval it allows.
    """
    from gear_twin_sim.calibration.parameters import PARAMETERS

    for p in free:
        if p.name not in RIG_VALUE:
            continue
        base = RIG_VALUE[p.name](rig)
        low, high = PARAMETERS[p.name].valid_range
        if base * p.lo < low or base * p.hi > high:
            raise CalibrationError(
                f'--free {p.name}={p.lo:g}:{p.hi:g}: the rig {rig_name} already has '
                f'{PARAMETERS[p.name].entries} = {base:g}, so the fitted value would span '
                f'{base * p.lo:g}..{base * p.hi:g}, outside {low:g}..{high:g}: give an '
                f'interval inside {low / base:g}:{high / base:g}')


@dataclass
class Item:
    """One scalar feature: where it comes from and its measured value."""

    bag: int
    kind: str          # 'harmonic', 'track', 'resonance_frequency', 'resonance_damping'
    label: str
    measured: float
    sigma: float
    weight: float = 1.0
    harmonic: int = 0  # k (1-based) for harmonics and tracks
    window: int = -1   # track window
    resonance: int = -1


def feature_items(features: Sequence[BagFeatures]) -> list[Item]:
    """The scalar features of the bags that enter the fit (floors applied)."""
    items: list[Item] = []
    for b, f in enumerate(features):
        if f.kind == 'constant':
            h1 = float(f.harmonics_um[0]) if f.harmonics_um.size else 0.0
            for k, value in enumerate(f.harmonics_um, start=1):
                if value > max(HARMONIC_FLOOR * h1, 1e-4):
                    items.append(Item(b, 'harmonic', f'bag{b} H{k}', float(value),
                                      SIGMA_AMPLITUDE, harmonic=k))
            continue
        track_items = []
        for k in range(f.track_um.shape[1]):
            track = f.track_um[:, k]
            peak = float(np.max(track)) if track.size else 0.0
            for w, value in enumerate(track):
                if peak > 0 and value > TRACK_FLOOR * peak and value > 1e-4:
                    track_items.append(Item(b, 'track', f'bag{b} track H{k + 1} w{w}',
                                            float(value), SIGMA_AMPLITUDE, harmonic=k + 1,
                                            window=w))
        weight = math.sqrt(HARMONIC_COUNT / len(track_items)) if track_items else 1.0
        for item in track_items:
            item.weight = weight
        items += track_items
        for r, res in enumerate(f.resonances):
            items.append(Item(b, 'resonance_frequency', f'bag{b} resonance {r} Hz',
                              float(res['frequency_hz']), SIGMA_FREQUENCY, resonance=r))
            zeta = res.get('damping_ratio')
            if zeta is not None and math.isfinite(zeta) and zeta > 0:
                items.append(Item(b, 'resonance_damping', f'bag{b} resonance {r} zeta',
                                  float(zeta), SIGMA_DAMPING, resonance=r))
    if not items:
        raise CalibrationError('the bags give no TE feature to fit')
    return items


def _nearest_peak(peaks: Sequence[Mapping[str, Any]], frequency_hz: float
                  ) -> Mapping[str, Any] | None:
    near = [p for p in peaks if abs(p['frequency_hz'] / frequency_hz - 1.0) <= PEAK_SEARCH]
    return min(near, key=lambda p: abs(p['frequency_hz'] - frequency_hz)) if near else None


class Problem:
    """The fit: bags' features, the surrogate and the free parameters.

    Args:
        features: the bags' features.
        base_doc: the rig document the fit starts from.
        mesh: the gear pair's mesh model.
        free: the parameters to estimate.
    """

    def __init__(self, features: Sequence[BagFeatures], base_doc: Mapping[str, Any],
                 mesh: Any, free: Sequence[FreeParameter]) -> None:
        from gear_twin_sim.calibration.parameters import nominal_values
        from gear_twin_sim.calibration.surrogate import TeSurrogate

        self.features = list(features)
        self.items = feature_items(self.features)
        self.free = list(free)
        self.surrogate = TeSurrogate(base_doc, mesh)
        self.base_doc = dict(base_doc)
        self.nominal = nominal_values(base_doc, [p.name for p in free])
        self.correction = np.zeros(len(self.items))
        self.measured = np.array([i.measured for i in self.items])
        self.sigma = np.array([i.sigma for i in self.items])
        self.weight = np.array([i.weight for i in self.items])

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Parameter values of the search variable x (log of the values)."""
        return {p.name: float(math.exp(v)) for p, v in zip(self.free, x, strict=True)}

    def predict(self, values: Mapping[str, float]) -> np.ndarray:
        """Surrogate prediction of every item (NaN where no peak is predicted)."""
        s = self.surrogate
        z1 = s.pinion_teeth
        k = np.arange(1, HARMONIC_COUNT + 1)
        per_bag: dict[int, tuple[np.ndarray, list]] = {}
        for b, f in enumerate(self.features):
            lr = s.at_load(values, f.pinion_torque_nm)
            if f.kind == 'constant':
                per_bag[b] = (lr.harmonics_um(f.pinion_speed_hz, z1), [])
                continue
            freqs = f.track_speed_hz[:, None] * k[None, :] * z1
            tracks = lr.harmonics_qs_um[None, :] * np.abs(lr.response(freqs))
            lo = float(np.min(f.track_speed_hz)) * z1
            hi = float(np.max(f.track_speed_hz)) * z1 * HARMONIC_COUNT
            per_bag[b] = (tracks, lr.peaks(0.5 * lo, 1.5 * hi))
        out = np.full(len(self.items), np.nan)
        for n, item in enumerate(self.items):
            f = self.features[item.bag]
            values_b, peaks = per_bag[item.bag]
            if item.kind == 'harmonic':
                out[n] = values_b[item.harmonic - 1]
            elif item.kind == 'track':
                out[n] = values_b[item.window, item.harmonic - 1]
            else:
                peak = _nearest_peak(peaks, f.resonances[item.resonance]['frequency_hz'])
                if peak is not None:
                    key = 'frequency_hz' if item.kind == 'resonance_frequency' \
                        else 'damping_ratio'
                    value = peak.get(key)
                    out[n] = np.nan if value is None else float(value)
        return out

    def start(self, x0: np.ndarray) -> np.ndarray:
        """The best point of a coarse search over the bounds (the fit's start; x0 included).

        Resonant features make the cost multi-modal (a harmonic amplified by one mode at one
        parameter set and by another elsewhere), so a local search from the nominal point can
        stop in the wrong valley: a grid of 7 points per parameter (one or two free), or a
        scrambled Sobol sample of at least 16 per parameter (more; rounded up to a power of 2),
        evaluated on the surrogate.
        """
        lo = np.log([p.lo for p in self.free])
        hi = np.log([p.hi for p in self.free])
        n = len(self.free)
        if n <= 2:
            axes = [np.linspace(a, b, START_GRID) for a, b in zip(lo, hi, strict=True)]
            points = np.stack(np.meshgrid(*axes, indexing='ij'), axis=-1).reshape(-1, n)
        else:
            from scipy.stats import qmc

            m = math.ceil(math.log2(16 * n))  # a power of 2 keeps Sobol's balance
            sample = qmc.Sobol(n, scramble=True, seed=0).random_base2(m)
            points = lo + sample * (hi - lo)
        points = np.vstack([np.clip(x0, lo, hi), points])
        costs = [float(np.sum(self.residuals(x) ** 2)) for x in points]
        return points[int(np.argmin(costs))]

    def residuals_of(self, predicted: np.ndarray, correction: np.ndarray | None = None
                     ) -> np.ndarray:
        """Weighted log residuals; a missing prediction counts as a 25 % miss."""
        corr = self.correction if correction is None else correction
        with np.errstate(divide='ignore', invalid='ignore'):
            r = np.log(predicted / self.measured) + corr
        r = np.where(np.isfinite(r), r, math.log(1.0 + PEAK_SEARCH))
        return r / self.sigma * self.weight

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """Residual vector of the search variable."""
        return self.residuals_of(self.predict(self.values(x)))

    def fit(self, x0: np.ndarray) -> Any:
        """Bounded least squares from x0 (log values)."""
        from scipy.optimize import least_squares

        lo = np.log([p.lo for p in self.free])
        hi = np.log([p.hi for p in self.free])
        x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
        return least_squares(self.residuals, x0, bounds=(lo, hi), diff_step=1e-3,
                             x_scale=1.0, xtol=1e-6, ftol=1e-8, max_nfev=200)


# ---- full time-domain model ------------------------------------------------------------------

def simulate_features(rig_text: str, gear_file: str, pinion_torque_nm: float,
                      pinion_speed_hz: float, profile: Sequence[Sequence[float]],
                      duration_s: float) -> dict[str, Any]:
    """Simulate one operating point with a rig (TOML text) and return its features.

    A top-level function of plain values (a Dask task). Constant speed: H1..H10 of a short
    record; a profile: the order tracks and resonances of the whole profile.
    """
    from gear_encoders.reconstruct import reconstruct
    from gear_twin_sim.scenario import OperatingPoint, Scenario
    from gear_twin_sim.simulation import Simulation, simulation_config

    with tempfile.TemporaryDirectory() as tmp:
        rig_path = Path(tmp) / 'rig.toml'
        rig_path.write_text(rig_text)
        point = OperatingPoint(pinion_speed_hz=pinion_speed_hz, load_stage=None,
                               pinion_torque_nm=pinion_torque_nm,
                               speed_profile=tuple(tuple(p) for p in profile))
        sim = Simulation(simulation_config(Scenario(operating_point=point,
                                                    gear_pair_file=gear_file,
                                                    rig_file=str(rig_path))))
        config = sim.rig_config()
        pinion, gear = [], []
        steps = max(1, math.ceil(duration_s / 0.05))
        for i in range(steps):
            chunk = sim.advance(min(0.05, duration_s - i * 0.05))
            pinion.append(chunk.edges['pinion'])
            gear.append(chunk.edges['gear'])
    te = reconstruct(pinion, gear, config)
    if not profile:
        h = te_harmonics_um(te.te_rad, te.edge_index, te.time_s, config, CHECK_SETTLE_S)
        return {'harmonics_um': h.tolist()}
    from gear_diagnostics.orders import order_analysis

    oa = order_analysis(te.te_rad, te.edge_index, te.time_s, config)
    return {'track_speed_hz': np.asarray(oa.speed_hz).tolist(),
            'track_um': np.asarray(oa.amplitude_um).tolist(),
            'resonances': [{'frequency_hz': r['frequency_hz'],
                            'damping_ratio': r.get('damping_ratio')} for r in oa.resonances]}


def _check_duration(f: BagFeatures) -> float:
    if f.kind == 'constant':
        from gear_twin_validation.calibrate_features import HUNTING_REVS

        return CHECK_SETTLE_S + (CHECK_HUNTING_PERIODS * HUNTING_REVS + 0.05) / f.pinion_speed_hz
    return float(f.duration_s) + 0.01


def full_model_features(problem: Problem, values: Mapping[str, float], gear_file: str,
                        mapper: Callable[..., list[Any]]) -> list[dict[str, Any]]:
    """Features of the time-domain model at ``values`` for every bag's operating point."""
    from gear_twin_sim.calibration.parameters import apply_parameters, rig_toml

    text = rig_toml(apply_parameters(problem.base_doc, values))
    jobs = []
    for f in problem.features:
        assert f.config is not None
        profile = [list(p) for p in (getattr(f.config.operating_point, 'speed_profile', ())
                                     or ())]
        jobs.append((text, gear_file, f.pinion_torque_nm, f.pinion_speed_hz, profile,
                     _check_duration(f)))
    return mapper(simulate_features, jobs)


def full_model_items(problem: Problem, sims: Sequence[Mapping[str, Any]]) -> np.ndarray:
    """The items' values in the time-domain model's features (NaN where it has none)."""
    out = np.full(len(problem.items), np.nan)
    for n, item in enumerate(problem.items):
        sim = sims[item.bag]
        f = problem.features[item.bag]
        if item.kind == 'harmonic':
            out[n] = sim['harmonics_um'][item.harmonic - 1]
        elif item.kind == 'track':
            speed = np.asarray(sim['track_speed_hz'])
            track = np.asarray(sim['track_um'])[:, item.harmonic - 1]
            order = np.argsort(speed)
            out[n] = float(np.interp(f.track_speed_hz[item.window], speed[order], track[order]))
        else:
            peak = _nearest_peak(sim['resonances'], f.resonances[item.resonance]['frequency_hz'])
            if peak is not None:
                key = 'frequency_hz' if item.kind == 'resonance_frequency' else 'damping_ratio'
                value = peak.get(key)
                out[n] = np.nan if value is None else float(value)
    return out


def local_mapper(fn: Callable[..., Any], jobs: Sequence[tuple]) -> list[Any]:
    """Run the jobs one after another in this process."""
    return [fn(*job) for job in jobs]


def dask_mapper(address: str) -> Callable[[Callable[..., Any], Sequence[tuple]], list[Any]]:
    """Run the jobs on a Dask scheduler (as ``gear-diagnostics sweep --scheduler``).

    Raises:
        CalibrationError: dask.distributed is missing or the scheduler cannot be reached.
    """
    try:
        from dask.distributed import Client
    except ImportError:
        raise CalibrationError('--scheduler needs dask.distributed installed') from None
    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise CalibrationError(f'cannot reach the Dask scheduler {address}: {exc}') from None

    def run(fn: Callable[..., Any], jobs: Sequence[tuple]) -> list[Any]:
        futures = [client.submit(fn, *job, pure=False) for job in jobs]
        return client.gather(futures)

    return run


# ---- report ----------------------------------------------------------------------------------

def identified(jac: np.ndarray) -> np.ndarray:
    """Which columns of the Jacobian constrain their parameter (not zero or near zero).

    A column whose norm is below ``UNIDENTIFIED`` of the largest one (or is zero) is a
    parameter the features do not change: its interval is unbounded, not [value, value].
    """
    norms = np.linalg.norm(np.nan_to_num(jac), axis=0)
    top = float(np.max(norms)) if norms.size else 0.0
    return (norms > UNIDENTIFIED * top) & (norms > 1e-12)


def _interval_report(problem: Problem, result: Any) -> tuple[dict[str, Any], list[list[float]]]:
    x = np.asarray(result.x)
    jac = np.asarray(result.jac)
    m, n = jac.shape
    keep = identified(jac)
    dof = max(m - int(keep.sum()), 1)
    s2 = float(2.0 * result.cost / dof)
    cov = np.full((n, n), np.nan)
    idx = np.flatnonzero(keep)
    if idx.size:
        sub = jac[:, idx]
        with contextlib.suppress(np.linalg.LinAlgError):
            cov[np.ix_(idx, idx)] = np.linalg.pinv(sub.T @ sub) * s2
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid='ignore', divide='ignore'):
        corr = cov / np.outer(sd, sd)
    params = {}
    for i, p in enumerate(problem.free):
        value = math.exp(x[i])
        at_bound = bool(abs(math.log(value / p.lo)) < BOUND_TOLERANCE
                        or abs(math.log(p.hi / value)) < BOUND_TOLERANCE)
        ci = [math.exp(x[i] - 1.96 * sd[i]), math.exp(x[i] + 1.96 * sd[i])] \
            if keep[i] and math.isfinite(sd[i]) else None
        params[p.name] = {'value': value, 'lo': p.lo, 'hi': p.hi, 'at_bound': at_bound,
                          'nominal': problem.nominal[p.name], 'identified': bool(keep[i]),
                          'ci95': ci}
    corr_list = [[float(v) if math.isfinite(v) else None for v in row] for row in corr]
    return params, corr_list


def convergence(params: Mapping[str, dict[str, Any]], values: Mapping[str, float],
                previous: Mapping[str, float]) -> tuple[bool, str | None]:
    """Set each parameter's ``change_last_pass``; converged unless one moved > 5 %.

    Args:
        params: the report's parameters (changed in place: ``change_last_pass`` added).
        values: the estimate after the last correction pass.
        previous: the estimate before it.

    Returns:
        (converged, the "not converged" note or None).
    """
    moved = []
    for name, p in params.items():
        p['change_last_pass'] = float(values[name] / previous[name] - 1.0)
        if p.get('identified', True) and abs(p['change_last_pass']) > CONVERGED_CHANGE:
            moved.append(f'{name} {p["change_last_pass"]:+.1%}')
    if not moved:
        return True, None
    return False, (f'not converged: the last correction pass moved {", ".join(moved)} (more '
                   f'than {CONVERGED_CHANGE:.0%}); run more --iterations, and take the change '
                   f'as the uncertainty, not the 95 % interval')


def _residual_table(problem: Problem, before: np.ndarray, after: np.ndarray,
                    surrogate_after: np.ndarray) -> list[dict[str, Any]]:
    rows = []
    for n, item in enumerate(problem.items):
        def rel(v: float, m: float = item.measured) -> float | None:
            return float(v / m - 1.0) if math.isfinite(v) else None
        rows.append({'feature': item.label, 'kind': item.kind, 'measured': item.measured,
                     'before': float(before[n]) if math.isfinite(before[n]) else None,
                     'after': float(after[n]) if math.isfinite(after[n]) else None,
                     'surrogate_after': float(surrogate_after[n])
                     if math.isfinite(surrogate_after[n]) else None,
                     'relative_before': rel(before[n]), 'relative_after': rel(after[n])})
    return rows


def _short(values: Mapping[str, float]) -> str:
    return ', '.join(f'{k}={v:.4g}' for k, v in values.items())


def _rms_log(problem: Problem, values: np.ndarray, kinds: tuple[str, ...]) -> float | None:
    sel = np.array([i.kind in kinds for i in problem.items]) & np.isfinite(values)
    if not sel.any():
        return None
    return float(np.sqrt(np.mean(np.log(values[sel] / problem.measured[sel]) ** 2)))


def calibrate(bags: Sequence[str], free: Sequence[FreeParameter], rig_file: str | None,
              gear_file: str | None, out: str | Path, force: bool = False,
              iterations: int = 2, mapper: Callable[..., list[Any]] = local_mapper,
              progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Fit the free parameters to the bags and write the calibrated rig file.

    Args:
        bags: measured bags (constant-speed runs and run-ups of one gear pair).
        free: parameters to estimate with their bounds.
        rig_file: rig to start from (packaged name or path; None: the packaged FZG rig).
        gear_file: gear pair (packaged name or path; None: the packaged FZG C pair).
        out: the rig file to write.
        force: use bags diagnosed "fault" or inconsistent.
        iterations: surrogate-correction passes with the time-domain model (0: surrogate only,
            with no full-model check).
        mapper: runs the full-model simulations (local, or Dask).
        progress: called with a line of progress.

    Returns:
        The report (see docs/calibration.md).

    Raises:
        CalibrationError: refused bags, bad parameters, or a rig that cannot be built.
    """
    from gear_twin_sim.calibration.parameters import apply_parameters, rig_toml
    from gear_twin_sim.errors import GearTwinSimError
    from gear_twin_sim.gear_config import load_gear_config
    from gear_twin_sim.mesh.model import MeshModel
    from gear_twin_sim.scenario import DEFAULT_RIG, file_path
    from gear_twin_sim.validation import load_rig

    say = progress or (lambda _line: None)
    start = time.perf_counter()
    if not bags:
        raise CalibrationError('give at least one bag')
    if not free:
        raise CalibrationError('give at least one --free parameter')
    names = [p.name for p in free]
    if len(set(names)) != len(names):
        raise CalibrationError(f'a parameter is free twice: {names}')
    resolved = [Path(b).resolve() for b in bags]
    twice = sorted({b for b, r in zip(bags, resolved, strict=True) if resolved.count(r) > 1})
    if twice:
        raise CalibrationError(f'bag given twice: {", ".join(twice)} (one run is one '
                               f'measurement)')
    features = [bag_features(b, force) for b in bags]
    check_same_pair(features)
    rig_name = rig_file or DEFAULT_RIG
    gear_name = gear_file or 'fzg_c'
    try:
        rig = load_rig(rig_file)
        gear_config = load_gear_config(str(file_path(gear_name)))
    except (GearTwinSimError, ValueError, OSError) as exc:
        raise CalibrationError(str(exc)) from None
    pair = gear_config.pair
    for f in features:
        g = f.config.gear_pair
        if pair_key(g) != pair_key(pair) and not force:
            raise CalibrationError(f'bag {f.path} is of another gear pair ({describe_pair(g)}) '
                                   f'than the model {gear_name} ({describe_pair(pair)}): give '
                                   f'its pair with --gear-config (or --force)')
    check_bounds_on_rig(free, rig, rig_name)
    mesh = MeshModel.from_config(gear_config)
    problem = Problem(features, rig.source, mesh, free)
    x0 = np.log([problem.nominal[p.name] for p in free])
    say(f'{len(problem.items)} features from {len(features)} bags; fitting '
        f'{", ".join(names)}')
    surrogate_before = problem.predict(problem.values(x0))
    full_before = np.full(len(problem.items), np.nan)
    full_after = np.full(len(problem.items), np.nan)
    if iterations > 0:
        say('before: time-domain model at the start rig')
        full_before = full_model_items(problem, full_model_features(
            problem, problem.values(x0), gear_name, mapper))
    say('coarse search on the surrogate')
    x_start = problem.start(x0)
    result = problem.fit(x_start)
    x = np.asarray(result.x)
    history = [{'pass': 0, 'model': 'surrogate', 'start': problem.values(x_start),
                'values': problem.values(x), 'cost': float(result.cost)}]
    for it in range(iterations):
        values = problem.values(x)
        say(f'pass {it + 1}: time-domain model at {_short(values)}')
        full = full_model_items(problem, full_model_features(problem, values, gear_name, mapper))
        with np.errstate(divide='ignore', invalid='ignore'):
            corr = np.log(full / problem.predict(values))
        problem.correction = np.where(np.isfinite(corr), corr, 0.0)
        result = problem.fit(x)
        x = np.asarray(result.x)
        history.append({'pass': it + 1, 'model': 'surrogate corrected at the last estimate',
                        'values': problem.values(x), 'cost': float(result.cost)})
    if iterations > 0:
        say(f'check: time-domain model at {_short(problem.values(x))}')
        full_after = full_model_items(problem, full_model_features(
            problem, problem.values(x), gear_name, mapper))
    values = problem.values(np.asarray(result.x))
    params, corr = _interval_report(problem, result)
    notes = []
    not_identified = [name for name, p in params.items() if not p['identified']]
    if not_identified:
        notes.append(f'not identified by these features (no sensitivity; no interval): '
                     f'{", ".join(not_identified)}')
    converged = True
    if len(history) > 1:  # how far the last correction pass moved each value (convergence)
        converged, note = convergence(params, values, history[-2]['values'])
        notes += [note] if note else []
    kinds = {'harmonics': ('harmonic',), 'tracks': ('track',),
             'resonance_frequencies': ('resonance_frequency',),
             'resonance_damping': ('resonance_damping',)}
    kept = 'fit'
    if np.isfinite(full_before).any() and np.isfinite(full_after).any():
        # the time-domain model is the judge: a fit it finds worse than the start is not taken
        every = tuple(k for group in kinds.values() for k in group)
        rms_before, rms_after = (_rms_log(problem, v, every) for v in (full_before, full_after))
        if rms_before is not None and rms_after is not None and rms_after > rms_before:
            kept = 'start'
            fitted = values
            values = problem.values(x0)
            full_after = full_before
            for name, entry in params.items():  # the interval belongs to the fitted value
                entry['fitted'], entry['value'] = fitted[name], values[name]
                entry['fitted_ci95'], entry['ci95'] = entry.get('ci95'), None
            notes.append(
                f'the time-domain model fits these bags worse at the fit ({_short(fitted)}: '
                f'RMS log residual {rms_after:.3g}) than at the start rig ({rms_before:.3g}): '
                'the start rig is written unchanged (each fitted value is under its '
                "parameter's fitted)")
            say(notes[-1])
    surrogate_after = problem.predict(values)
    before = full_before if np.isfinite(full_before).any() else surrogate_before
    after = full_after if np.isfinite(full_after).any() else surrogate_after
    doc = apply_parameters(rig.source, values)
    header = (f'Calibrated by gear-twin-sim calibrate from {len(bags)} bags, starting from '
              f'{rig_name}.\n' + '\n'.join(f'{k} = {v:.6g}' for k, v in values.items()))
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(rig_toml(doc, header))
    try:
        load_rig(out_path)
    except (GearTwinSimError, ValueError) as exc:
        raise CalibrationError(f'the calibrated rig {out_path} does not load: {exc}') from None
    pairs = [[a.name, b.name] for i, a in enumerate(free) for j, b in enumerate(free)
             if i < j and corr[i][j] is not None and abs(corr[i][j]) > CORRELATED]
    return {
        'parameters': params,
        'not_identified': not_identified,
        'converged': converged,
        'notes': notes,
        'correlation': {'names': names, 'matrix': corr,
                        'not_separable': pairs, 'threshold': CORRELATED},
        'rig_file': str(out_path),
        'start_rig': rig_name,
        'kept': kept,
        'bags': [f.summary() for f in features],
        'features': len(problem.items),
        'residual_rms_log': {
            name: {'before': _rms_log(problem, before, k), 'after': _rms_log(problem, after, k),
                   'surrogate_after': _rms_log(problem, surrogate_after, k)}
            for name, k in kinds.items()},
        'residuals': _residual_table(problem, before, after, surrogate_after),
        'before_is': 'time-domain model' if np.isfinite(full_before).any() else 'surrogate',
        'after_is': 'time-domain model' if np.isfinite(full_after).any() else 'surrogate',
        'passes': history,
        'optimizer': {'status': int(result.status), 'message': str(result.message),
                      'evaluations': int(result.nfev)},
        'wall_s': time.perf_counter() - start,
    }
