"""Chunked run of the dynamic model: what the `simulate` CLI and the ROS node both drive.

`Simulation(simulation_config(scenario))` builds the 36-DOF system of a scenario
(`gear_twin_sim.scenario`: rig file + gear file + faults, encoders, timer, operating point),
starts from the quasi-static solution (no start-up transient) and `advance(duration_s)`
integrates on, returning both encoders' edges (the encoder model, `encoder_model.EncoderModel`,
fed with the encoder nodes' total angle and speed at every step) and a decimated ground-truth
TE. The state, the encoder models and the step counter persist between calls, so any chunking
of a run gives exactly the steps, edges and TE of one long call.

At a varying speed (``operating_point.speed_profile``) the rigid-body motion theta_r(t) is the
exact integral of the piecewise linear profile (rigid_motion.RigidMotion): it places the mesh
cells, the contact-line events (by inverting theta_r(t)), the encoders' total angles and
speeds, and the ground truth; its acceleration drives F_e2 = -M R theta_r'' (Eq. 3), taken as
the exact average over each step (a profile breakpoint inside a step injects no spurious
impulse). The motor's speed control supplies the rigid-body inertial torque (R^T M R
theta_r'' at the drive node, a feed-forward): the structure is loaded by F_e2 less that
torque, so the shafts carry the torque that accelerates the inertia beyond them and the soft
speed-control spring takes no mean twist. The loop pre-twist is set once for the (constant)
load torque. With a gyroscopic matrix G1 the Newmark operators depend on Omega1: they are
built per GYRO_BIN_HZ bin of pinion speed and cached (docs/dynamic_model.md).

Two solvers integrate the same equation with the same scheme (``SimulationConfig.solver``):
'fast' (the default; dynamics.fast_solver: modal coordinates and the contact solve on groups
of equal-law cells) and 'reference' (dynamics.newmark.run_steps, the 36-DOF loop the fast one
is checked against; docs/performance.md gives the accuracy budget and the cost of each).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from gear_msgs_py.errors import ConfigError
from gear_msgs_py.messages import EdgeBatch, TrueTeBatch
from gear_msgs_py.rig_config import (
    Encoder,
    GearPair,
    OperatingPoint,
    RigConfig,
    Timer,
    check_pinion_speed,
    nominal_speed_range_hz,
)
from gear_msgs_py.rig_config import Scenario as RunDescription
from gear_msgs_py.rigid_motion import RigidMotion
from gear_twin_sim.dynamics import newmark as nm
from gear_twin_sim.dynamics.damping import modal_damping_matrix
from gear_twin_sim.dynamics.elements import THETA, node_dofs
from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.dynamics.fast_solver import FastSolver
from gear_twin_sim.dynamics.mesh_coupling import CellHistory, contact_events
from gear_twin_sim.dynamics.results import StepResults
from gear_twin_sim.dynamics.system import (
    CONTACT_TOLERANCE_M,
    MAX_CONTACT_ITERATIONS,
    DynamicSystem,
)
from gear_twin_sim.encoder_imperfections import EncoderImperfections
from gear_twin_sim.encoder_model import EncoderModel
from gear_twin_sim.mesh.model import MeshModel
from gear_twin_sim.numba_cache import prepare_kernels
from gear_twin_sim.scenario import (
    WHEELS,
    Encoders,
    EncoderSpec,
    Scenario,
    ScenarioError,
    file_label,
    pit_faults,
    resolve,
    scenario_to_dict,
)
from gear_twin_sim.scenario import OperatingPoint as ScenarioPoint

CHUNK_STEPS = 4096
#: Longest run one simulation may be asked for (s of simulated time): twin_sim_node's
#: ``duration_s`` range and ``gear-twin-sim simulate --duration``. Up to it the simulated
#: time in integer nanoseconds and the edge indices stay far inside int64.
MAX_DURATION_S = 1.0e7
#: With a gyroscopic matrix, the Newmark operators at a varying speed are those of the pinion
#: speed rounded to this bin (Hz). On the default rig at stage 7 the most speed-sensitive mode
#: moves by 3.3e-4 of its frequency per Hz of pinion speed (1532 Hz: -0.5 Hz per Hz at 50 Hz;
#: dynamics.modal.spinning_modes), so half a bin is a frequency error of 1.7e-4 at most, far
#: inside any resonance's half-power band; a set costs ~25 ms to build (docs/dynamic_model.md).
GYRO_BIN_HZ = 1.0
#: The time integrations `Simulation` can use (SimulationConfig.solver).
SOLVERS = ('fast', 'reference')


@dataclass(frozen=True)
class SimulationConfig:
    """What to simulate: a scenario and the solver's options.

    Build it from a scenario with `simulation_config`; then ``scenario`` is the run and the
    fields from ``load_stage`` to ``timer`` only mirror it. Constructed with keywords and no
    scenario, those fields describe the run (`to_scenario` makes the scenario of them).

    Attributes:
        load_stage: FZG load stage 4..10 (sets the pinion torque) or None with
            ``pinion_torque_nm``.
        pinion_speed_hz: rigid-body pinion speed (Hz).
        pit: 'none', 'paper' or a TOML file with [[pits]] (without a scenario).
        time_step_s: solver step (None: the rig file's converged default).
        rig_file: structure TOML, packaged name or path (None: packaged FZG rig).
        gear_file: gear TOML, packaged name or path (None: packaged FZG C gear).
        pinion_torque_nm: explicit torque when load_stage is None.
        true_te_decimation: keep one ground-truth TE sample every this many steps.
        seed: scenario seed (encoder imperfections).
        encoder_imperfections: dict for EncoderImperfections.from_dict (empty: ideal).
        lundberg: False makes the cells linear (check cases only).
        rigid_structure: True makes shafts and bearings 1e4 x stiffer (check cases only).
        timer: the edge timer.
        encoders: False skips the edge generation (check cases at very low speed, where the
            mesh-mode ringing after a contact-count step can turn a shaft briefly backwards,
            which a single-channel encoder model cannot represent).
        scenario: the run (None: the fields above).
        speed_profile: ((t_s, pinion_speed_hz), ...) without a scenario (empty: constant).
        gyroscopic: include Omega1 G1 (the shafts' and disks' gyroscopic coupling): True
            always, False never, None (default) at a varying speed only, so that constant-speed
            runs keep the results of the model without it (the reference bags in bags/;
            docs/dynamic_model.md 3a).
        solver: 'fast' (modal coordinates, grouped contact cells: dynamics.fast_solver) or
            'reference' (the 36-DOF loop of dynamics.newmark); docs/performance.md.
    """

    load_stage: int | None = 7
    pinion_speed_hz: float = 30.0
    pit: str = 'none'
    time_step_s: float | None = None
    rig_file: str | None = None
    gear_file: str | None = None
    pinion_torque_nm: float | None = None
    true_te_decimation: int = 10
    seed: int = 0
    encoder_imperfections: dict | None = None
    lundberg: bool = True
    rigid_structure: bool = False
    timer: Timer = field(default_factory=Timer)
    encoders: bool = True
    scenario: Scenario | None = None
    speed_profile: tuple[tuple[float, float], ...] = ()
    gyroscopic: bool | None = None
    solver: str = 'fast'

    def to_scenario(self) -> Scenario:
        """The scenario of this run.

        Raises:
            ModelError: a value no scenario can have (load stage, torque, speed, seed, pit).
        """
        if self.scenario is not None:
            return self.scenario
        try:
            point = ScenarioPoint(
                pinion_speed_hz=self.pinion_speed_hz, load_stage=self.load_stage,
                pinion_torque_nm=None if self.load_stage is not None else self.pinion_torque_nm,
                seed=self.seed, speed_profile=tuple(self.speed_profile))
            spec = EncoderSpec(imperfections=dict(self.encoder_imperfections or {}))
            return Scenario(operating_point=point,
                            gear_pair_file=str(self.gear_file or 'fzg_c'),
                            rig_file=str(self.rig_file or 'fzg_rig'),
                            encoders=Encoders(spec, spec), timer=self.timer,
                            faults=pit_faults(self.pit))
        except ScenarioError as exc:
            raise ModelError(str(exc)) from None

    def torque_nm(self) -> float:
        """Return the pinion torque (N m) of the load stage or the explicit value.

        Raises:
            ModelError: unknown load stage or no torque given.
        """
        return self.to_scenario().operating_point.torque_nm()


def simulation_config(scenario: Scenario, **solver: object) -> SimulationConfig:
    """The simulation of ``scenario`` (the one way from a scenario to the solver's input).

    ``solver`` sets the solver's options: ``time_step_s``, ``true_te_decimation``,
    ``lundberg``, ``rigid_structure``, ``encoders``, ``gyroscopic``, ``solver``.
    """
    op = scenario.operating_point
    return SimulationConfig(
        load_stage=op.load_stage, pinion_speed_hz=op.pinion_speed_hz,
        pit='none' if scenario.healthy else 'scenario', rig_file=scenario.rig_file,
        gear_file=scenario.gear_pair_file, pinion_torque_nm=op.pinion_torque_nm, seed=op.seed,
        encoder_imperfections=dict(scenario.encoders.pinion.imperfections),
        timer=scenario.timer, scenario=scenario, speed_profile=op.speed_profile, **solver)


@dataclass(frozen=True)
class SimChunk:
    """Output of one `advance` call.

    Attributes:
        edges: 'pinion' and 'gear' EdgeBatch of the chunk (empty dict without encoders).
        true_te: decimated ground truth (time, rigid pinion angle, TE at the gear bodies).
        steps: per-step results of the chunk.
    """

    edges: dict[str, EdgeBatch]
    true_te: TrueTeBatch
    steps: StepResults


class Simulation:
    """A running dynamic simulation (state kept between `advance` calls)."""

    def __init__(self, config: SimulationConfig | None = None) -> None:
        """Build the system, its damping and Newmark operators, and the quasi-static start.

        Raises:
            ModelError: invalid configuration (speed, step, files, pits).
        """
        prepare_kernels()  # once per process, before the first kernel runs
        self.config = cfg = config or SimulationConfig()
        try:
            check_pinion_speed(cfg.to_scenario().operating_point.pinion_speed_hz)
        except ConfigError as exc:
            raise ModelError(str(exc)) from None
        if cfg.solver not in SOLVERS:
            raise ModelError(f'solver must be one of {", ".join(SOLVERS)}, got {cfg.solver!r}')
        if cfg.true_te_decimation < 1:
            raise ModelError(f'true_te_decimation must be >= 1, got {cfg.true_te_decimation}')
        resolved = resolve(cfg.to_scenario())
        #: the scenario with every default filled in (the rig's encoder nodes)
        self.scenario = resolved.scenario
        self.rig = resolved.rig.rigid() if cfg.rigid_structure else resolved.rig
        self.gear_config = gear_cfg = resolved.gear_config
        self.pits = gear_cfg.pits
        self.mesh = MeshModel.from_config(gear_cfg)
        torque = self.scenario.operating_point.torque_nm()
        self.system = DynamicSystem(self.rig, self.mesh, torque, cfg.lundberg)
        self.dt_s = float(cfg.time_step_s or self.rig.time_step_s)
        if not 0.0 < self.dt_s < 1e-3:
            raise ModelError(f'time step must be in (0, 1e-3) s, got {self.dt_s}')
        op = self.scenario.operating_point
        #: the rigid-body pinion motion theta_r(t) (constant speed or the speed profile)
        self.motion = RigidMotion(op.speed_profile, op.pinion_speed_hz)
        #: the pinion speed at t = 0 (rad/s)
        self.omega = 2.0 * math.pi * op.pinion_speed_hz
        sysm = self.system
        self.mean_mesh_moments = sysm.mean_mesh_moments()
        k_bar = sysm.stiffness + sysm.mesh_stiffness_matrix(self.mean_mesh_moments)
        self.damping = modal_damping_matrix(sysm.mass, k_bar, self.rig.modal_damping)
        #: load per unit rigid acceleration: F_e2 = -M R plus the motor's feed-forward torque
        #: R^T M R at the drive node (no net load on the rigid-body mode)
        self.inertial_load = _inertial_load(sysm)
        gyro = getattr(sysm, 'gyroscopic', None)
        if gyro is None:
            gyro = getattr(sysm.assembly, 'gyroscopic', None)
        if not (cfg.gyroscopic if cfg.gyroscopic is not None else not self.motion.constant):
            gyro = None
        #: G1 (None: no gyroscopic term, or all zero)
        self.gyroscopic = None if gyro is None or not np.any(gyro) else np.asarray(gyro, float)
        self._operator_cache: dict[float, tuple[nm.NewmarkOperators, nm.SubStepTable]] = {}
        self.operators, self.sub_steps = self._operators_at(self._operator_speed(self.omega))
        self.step_count = 0
        self._requested_s = 0.0
        self._start_quasi_static()
        #: the fast solver (None: the reference loop of newmark.run_steps)
        self.fast: FastSolver | None = None
        if cfg.solver == 'fast':
            self.fast = FastSolver(sysm, self.damping, self.mean_mesh_moments, self.dt_s,
                                   CONTACT_TOLERANCE_M, MAX_CONTACT_ITERATIONS,
                                   self.inertial_load, self.gyroscopic)
            self.fast.set_state(self.x, self.v, self.a, self.p)
        self.encoders = {
            e.name: EncoderModel(e, self.scenario.timer, EncoderImperfections.from_dict(
                self.scenario.encoders.of(e.name).imperfections),
                self.scenario.operating_point.seed) for e in self._encoders()
        }
        self._history = CellHistory.empty(CHUNK_STEPS, self.mesh.max_cells)
        self._memory = np.zeros((3, self.mesh.max_cells))
        self._memory_pair = np.full(self.mesh.max_cells, -1, np.int64)
        self._run(0)  # load the compiled step loop now, not inside the first timed chunk
        self._started = False

    def _operator_speed(self, omega: float) -> float:
        """The speed (rad/s) whose operators a step at rigid speed ``omega`` uses.

        Without a gyroscopic term one set serves every speed (key 0); at a constant speed the
        exact speed; at a varying speed the GYRO_BIN_HZ bin's centre.
        """
        if self.gyroscopic is None:
            return 0.0
        if self.motion.constant:
            return self.omega
        step = 2.0 * math.pi * GYRO_BIN_HZ
        return round(omega / step) * step

    def _operators_at(self, speed: float) -> tuple[nm.NewmarkOperators, nm.SubStepTable]:
        """The step and sub-step operators at operator speed ``speed`` (built once, cached)."""
        cached = self._operator_cache.get(speed)
        if cached is None:
            sysm = self.system
            gyro = None if self.gyroscopic is None else speed * self.gyroscopic
            args = (sysm.mass, self.damping, sysm.stiffness, sysm.force, sysm.basis,
                    sysm.rigid_mode, self.dt_s)
            extra = {'gyroscopic': gyro, 'inertial_load': self.inertial_load}
            cached = (nm.newmark_operators(*args, **extra), nm.sub_step_table(*args, **extra))
            if len(self._operator_cache) >= 64:  # a long run-up: keep the memory bounded
                self._operator_cache.pop(next(iter(self._operator_cache)))
            self._operator_cache[speed] = cached
        return cached

    @contextmanager
    def _accelerating(self, alpha: float) -> Iterator[None]:
        """The system's load vector includes the inertial load of rigid acceleration ``alpha``."""
        sysm = self.system
        force = sysm.force
        if alpha:
            sysm.force = force + alpha * self.inertial_load
        try:
            yield
        finally:
            sysm.force = force

    def _start_quasi_static(self) -> None:
        """Set x, v, a from the quasi-static trajectory around t = 0 (no start-up transient).

        At a varying speed the trajectory is that of the profile's first segment (its speed and
        acceleration at t = 0: the inertial load included).
        """
        h = self.dt_s
        if self.motion.constant:
            angles = np.array([-h, 0.0, h]) * self.omega
        else:
            angles = self.motion.angle(np.array([-h, 0.0, h]))
        with self._accelerating(self.motion.initial_accel):
            qs = self.system.quasi_static(angles)
        self.x = qs.x[1].copy()
        self.v = (qs.x[2] - qs.x[0]) / (2.0 * h)
        self.a = (qs.x[2] - 2.0 * qs.x[1] + qs.x[0]) / (h * h)
        # contact state: p, g and the tangent G at t = 0 (quasi-static: U g = F0 - K_c x)
        force = self.system.force + self.motion.initial_accel * self.inertial_load
        g0 = np.linalg.lstsq(self.system.basis, force - self.system.stiffness @ self.x,
                             rcond=None)[0]
        self.p = np.concatenate([qs.p[1], g0, qs.mesh_moments[1].ravel()])

    def _encoders(self) -> tuple[Encoder, Encoder]:
        """The two encoders: line counts of the scenario, nodes of the rig (or the scenario)."""
        specs = self.scenario.encoders
        return tuple(Encoder(w, w, specs.of(w).pulses_per_rev,
                             getattr(self.rig, f'{w}_encoder_node')) for w in WHEELS)

    @property
    def time_s(self) -> float:
        """Simulated time so far (s)."""
        return self.step_count * self.dt_s

    def rig_config(self) -> RigConfig:
        """Return the run's self-description (gear pair, encoders, timer, scenario, model).

        ``scenario.resolved`` is the resolved scenario (`scenario.scenario_to_dict`): the run
        can be made again from the bag alone. With a speed profile, ``operating_point`` carries
        it and ``model['modes']`` lists the averaged model's modes ({frequency_hz,
        mesh_strain_energy_share}) at the profile's mean speed, for a Campbell plot from the bag.
        """
        g = self.mesh.geometry
        pair = self.gear_config.pair
        cfg = self.config
        scenario = self.scenario
        op = scenario.operating_point
        imperfections = [dict(scenario.encoders.of(w).imperfections) for w in WHEELS]
        model = {
            'simulator': 'gear_twin_sim.dynamics (36-DOF, Newmark beta 1/4 gamma 1/2)',
            'rig': _jsonable(self.rig.source),
            'rigid_structure': cfg.rigid_structure,
            'gear_file': file_label(scenario.gear_pair_file),
            'foundation': self.gear_config.mesh.foundation,
            'cells_per_line': self.gear_config.mesh.cells_per_line,
            'lundberg': cfg.lundberg,
            'time_step_s': self.dt_s,
            'modal_damping': self.rig.modal_damping,
            'loop_pretwist_rad': self.system.loop_pretwist_rad,
            'contact_tolerance_m': CONTACT_TOLERANCE_M,
            'true_te_decimation': cfg.true_te_decimation,
        }
        if cfg.solver != 'reference':
            # a reference-solver run keeps the model description of before (and of the bags
            # made before the fast solver existed): no key means the reference solver
            model['solver'] = cfg.solver
        if op.speed_profile:  # a constant-speed run keeps the model description of before
            model['modes'] = self._modes_list()
            model['modes_pinion_speed_hz'] = 0.5 * sum(
                nominal_speed_range_hz(self.rig_operating_point()))
            model['gyroscopic'] = self.gyroscopic is not None
            model['gyroscopic_speed_bin_hz'] = GYRO_BIN_HZ
            model['motor_feed_forward'] = 'rigid-body inertial torque at the drive node'

        return RigConfig(
            gear_pair=GearPair(
                pinion_teeth=pair.pinion_teeth, gear_teeth=pair.gear_teeth,
                normal_module_m=pair.normal_module_m, pressure_angle_rad=pair.pressure_angle_rad,
                helix_angle_rad=pair.helix_angle_rad, face_width_m=pair.face_width_m,
                profile_shift=tuple(pair.profile_shift),
                centre_distance_m=pair.centre_distance_m,
                base_radius_m=tuple(g.base_radius_m)),
            encoders=self._encoders(), timer=scenario.timer,
            operating_point=self.rig_operating_point(),
            scenario=RunDescription(
                name=scenario_name(scenario), seed=op.seed,
                pits=tuple(_jsonable(asdict(p)) for p in self.pits),
                # one set for both disks; with two different ones only in ``resolved``
                encoder_imperfections=imperfections[0] if imperfections[0] == imperfections[1]
                else {},
                resolved=scenario_to_dict(scenario)),
            model=model,
        )

    def _modes_list(self) -> list[dict[str, float]]:
        """The averaged model's modes at the run's mean speed (an offline Campbell plot's).

        {frequency_hz, mesh_strain_energy_share} per mode with a non-zero frequency: the
        spinning (gyroscopic) modes at the mean of the profile's lowest and highest speed
        (dynamics.modal.spinning_modes), or the modes at rest where that is not available.
        """
        from gear_twin_sim.dynamics import modal

        lo, hi = nominal_speed_range_hz(self.rig_operating_point())
        spinning = getattr(modal, 'spinning_modes', None)
        if spinning is not None:
            modes = spinning(self.system, 0.5 * (lo + hi), damping=self.damping,
                             mesh_moments=self.mean_mesh_moments)
            pairs = zip(modes.frequency_hz, modes.mesh_share, strict=True)
        else:
            rest = modal.modal_analysis(self.system, self.mean_mesh_moments)
            pairs = zip(rest.frequency_hz, rest.mesh_share, strict=True)
        return [{'frequency_hz': float(f), 'mesh_strain_energy_share': float(share)}
                for f, share in pairs if f > 1e-6]

    def rig_operating_point(self) -> OperatingPoint:
        """The run's operating point as the rig config states it (speed profile included)."""
        op = self.scenario.operating_point
        return OperatingPoint(op.pinion_speed_hz, op.load_stage, self.system.pinion_torque_nm,
                              speed_profile=op.speed_profile)

    def advance(self, duration_s: float) -> SimChunk:
        """Integrate on by ``duration_s`` (whole steps; requests accumulate) and return the chunk.

        Raises:
            ModelError: duration negative or not finite.
            SolverError: the contact loop failed to converge.
        """
        if not math.isfinite(duration_s) or duration_s < 0.0:
            raise ModelError(f'duration must be finite and >= 0 s, got {duration_s}')
        # the requested end times accumulate, so chunks summing to T give the steps of one T run
        self._requested_s += duration_s
        end_step = round(self._requested_s / self.dt_s)
        parts = []
        if not self._started:
            parts.append(self._initial_row())
            self._started = True
        if self.fast is not None and self.step_count < end_step:
            parts.append(self._advance_fast(end_step - self.step_count))
        while self.step_count < end_step:
            parts.append(self._run(self._chunk_steps(min(CHUNK_STEPS,
                                                         end_step - self.step_count))))
        if not parts:
            steps = self._empty()
        else:
            steps = parts[0] if len(parts) == 1 else StepResults.concatenate(parts)
        edges = {}
        if self.config.encoders:
            edges = {
                'pinion': self.encoders['pinion'].push(
                    steps.time_s, steps.pinion_encoder_angle_rad,
                    steps.pinion_encoder_speed_rad_s),
                'gear': self.encoders['gear'].push(
                    steps.time_s, steps.gear_encoder_angle_rad, steps.gear_encoder_speed_rad_s),
            }
        # the samples are consecutive steps: every decimation-th from the first multiple of it
        decimation = self.config.true_te_decimation
        first = round(float(steps.time_s[0]) / self.dt_s) if steps.time_s.size else 0
        keep = slice((-first) % decimation, None, decimation)
        true_te = TrueTeBatch(time_s=steps.time_s[keep].copy(),
                              pinion_angle_rad=steps.pinion_angle_rad[keep].copy(),
                              te_rad=steps.te_rad[keep].copy(),
                              encoder_te_rad=steps.encoder_te_rad[keep].copy())
        return SimChunk(edges, true_te, steps)

    def _chunk_steps(self, steps: int) -> int:
        """``steps``, cut where the operator speed changes (the steps after share one set).

        The fast solver takes each step's own speed: its chunks are never cut.
        """
        if self.gyroscopic is None or self.motion.constant or steps <= 1 or self.fast:
            return steps
        k = self.step_count + 1 + np.arange(steps)
        speeds = self.motion.speed(k * self.dt_s)
        keys = np.array([self._operator_speed(w) for w in speeds[[0, -1]]])
        if keys[0] == keys[1]:
            return steps
        step = 2.0 * math.pi * GYRO_BIN_HZ
        bins = np.round(speeds / step)
        change = np.flatnonzero(bins != bins[0])
        return int(change[0]) if change.size else steps

    def _run(self, steps: int) -> StepResults:
        """Integrate ``steps`` steps (0: only load the compiled loop) and return their results."""
        k = self.step_count + 1 + np.arange(steps)
        time = k * self.dt_s
        start = self.step_count * self.dt_s
        motion = self.motion
        if motion.constant:
            angles = self.omega * time
            speeds: np.ndarray | float = self.omega
            accel = np.zeros(steps)
        else:
            # F_e2 per step: the exact mean acceleration over it (a breakpoint inside a step
            # gives the weighted mean of both slopes, the step's true change of speed)
            angles, speeds, accel = motion.steps(time, self.dt_s)
        if self.fast is not None:
            return self._run_fast(steps, time, start, angles, speeds, accel)
        if motion.constant:
            events = contact_events(self.mesh, self.omega * start, angles, nm.SUB_STEPS,
                                    stiffness_scale=self.system.mesh_stiffness_scale)
            ops, table = self.operators, self.sub_steps
        else:
            events = contact_events(self.mesh, float(motion.angle(start)), angles, nm.SUB_STEPS,
                                    motion.time_of_angle, time, start,
                                    stiffness_scale=self.system.mesh_stiffness_scale)
            ops, table = self._operators_at(self._operator_speed(
                float(speeds[0]) if steps else self.omega))
        h = self.system.cells(angles, self._history)
        out = np.empty((steps, nm.N_OUT))
        failures = nm.run_steps(
            self.x, self.v, self.a, self.p, ops.a_state, ops.y_force,
            ops.y_inertial, ops.z, ops.s, ops.u, ops.coefficients, self.dt_s, accel,
            h.n_cells, h.line, h.axial, h.length, h.compliance, h.separation, h.radius, h.pair,
            self.system.coefficient, self.system.offset, self.system.output_dofs,
            self.system.ratio, CONTACT_TOLERANCE_M, MAX_CONTACT_ITERATIONS, self._memory,
            self._memory_pair, out, events.kernel_args(table.kernel_args()))
        nm.check_failures(failures, steps)
        self.step_count += steps
        return StepResults.from_loop(time, angles, out, speeds, self.system.ratio,
                                     self.mesh.geometry.base_radius_m[0])

    def _advance_fast(self, n: int) -> StepResults:
        """`_run` of ``n`` steps through the fast solver, as chunks of at most CHUNK_STEPS.

        The same chunks as `_run` (the fast solver's are never cut), their outputs written
        into one array and converted once.
        """
        fast = self.fast
        motion = self.motion
        first = self.step_count
        time = (first + 1 + np.arange(n)) * self.dt_s
        if motion.constant:
            angles = self.omega * time
            speeds: np.ndarray | float = self.omega
            speed_array = np.full(n, self.omega)
            accel = np.zeros(n)
        else:
            angles, speeds, accel = motion.steps(time, self.dt_s)
            speed_array = speeds
        out = np.empty((n, nm.N_OUT))
        for i in range(0, n, CHUNK_STEPS):
            j = min(i + CHUNK_STEPS, n)
            start = (first + i) * self.dt_s
            if motion.constant:
                failures = fast.run(self.omega * start, angles[i:j], accel[i:j],
                                    speed_array[i:j], out=out[i:j])[1]
            else:
                failures = fast.run(float(motion.angle(start)), angles[i:j], accel[i:j],
                                    speed_array[i:j], motion.time_of_angle, time[i:j], start,
                                    out=out[i:j])[1]
            nm.check_failures(failures, j - i)
            self.step_count = first + j
        self.x, self.v, self.a = fast.physical()
        self.p = fast.pst
        return StepResults.from_loop(time, angles, out, speeds, self.system.ratio,
                                     self.mesh.geometry.base_radius_m[0])

    def _run_fast(self, steps: int, time: np.ndarray, start: float, angles: np.ndarray,
                  speeds: np.ndarray | float, accel: np.ndarray) -> StepResults:
        """`_run` through the fast solver (the same steps, events and outputs)."""
        fast = self.fast
        motion = self.motion
        if motion.constant:
            out, failures = fast.run(self.omega * start, angles, accel,
                                     np.full(steps, self.omega))
        else:
            out, failures = fast.run(float(motion.angle(start)), angles, accel,
                                     np.asarray(speeds, float), motion.time_of_angle, time, start)
        nm.check_failures(failures, steps)
        self.step_count += steps
        self.x, self.v, self.a = fast.physical()
        self.p = fast.pst
        return StepResults.from_loop(time, angles, out, speeds, self.system.ratio,
                                     self.mesh.geometry.base_radius_m[0])

    def _initial_row(self) -> StepResults:
        """The t = 0 sample (quasi-static start) so encoders see the run from its start."""
        out = np.zeros((1, nm.N_OUT))
        d = self.system.output_dofs
        out[0, nm.OUT_TE_RAD] = self.system.te_rad(self.x)
        out[0, nm.OUT_DEFLECTION_M] = self.p[0]
        out[0, nm.OUT_PINION_ANGLE] = self.x[d[2]]
        out[0, nm.OUT_GEAR_ANGLE] = self.x[d[3]]
        out[0, nm.OUT_PINION_SPEED] = self.v[d[2]]
        out[0, nm.OUT_GEAR_SPEED] = self.v[d[3]]
        with self._accelerating(self.motion.initial_accel):
            qs = self.system.quasi_static(np.zeros(1))
        out[0, nm.OUT_FORCE_N] = qs.force_n[0]
        out[0, nm.OUT_LOADED_CELLS] = out[0, nm.OUT_ACTIVE_CELLS] = 1
        out[0, nm.OUT_TOOTH_PAIRS] = 1
        return StepResults.from_loop(np.zeros(1), np.zeros(1), out, self.omega,
                                     self.system.ratio, self.mesh.geometry.base_radius_m[0])

    def _empty(self) -> StepResults:
        return StepResults.from_loop(np.zeros(0), np.zeros(0), np.zeros((0, nm.N_OUT)),
                                     self.omega, self.system.ratio,
                                     self.mesh.geometry.base_radius_m[0])


def _inertial_load(system: DynamicSystem) -> np.ndarray:
    """The structure's load per unit rigid-body pinion acceleration (N m per rad/s^2).

    F_e2 = -M R theta_r'' (Eq. 3) plus the motor's torque J R_d theta_r'' at the drive node,
    J = R^T M R the rigid-body inertia referred to the pinion: the speed control supplies the
    torque that accelerates the whole rig, so the load does no work on the rigid-body mode
    (R^T load = 0) and each shaft carries the torque of the inertia beyond it.
    """
    mode = system.rigid_mode
    inertia = float(mode @ system.mass @ mode)
    drive = node_dofs(system.rig.drive_node)[THETA]
    load = -(system.mass @ mode)
    load[drive] += inertia / mode[drive]
    return load


def scenario_name(scenario: Scenario) -> str:
    """A short name: 'healthy' or the faults, e.g. 'pit paper pinion 0'."""
    if scenario.healthy:
        return 'healthy'
    names = []
    for fault in scenario.faults:
        table = fault.to_table()
        words = [fault.kind, str(table.get('preset', '')), fault.wheel,
                 '' if fault.tooth is None else str(fault.tooth)]
        names.append(' '.join(w for w in words if w))
    return ' + '.join(names)


def _jsonable(value: object) -> object:
    """Return ``value`` with tuples as lists and Paths as strings (JSON-ready)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value
