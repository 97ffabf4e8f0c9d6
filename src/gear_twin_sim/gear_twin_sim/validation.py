"""Physical checks of the input files that the parsers alone cannot make.

`gear_config` parses a gear or pit file value by value; whether the values make a gear pair that
meshes, and whether a pit lies on a tooth, needs the involute geometry (ISO 21771, computed by
`mesh.geometry`). The rig structure file is parsed by `dynamics.rig_model`; whether its mesh
nodes sit on two different shafts is checked here. Every check raises a ValueError subclass
whose message names the file, so the CLIs print it as their one-line error and the node refuses
the scenario with it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gear_twin_sim.errors import ScenarioError
from gear_twin_sim.gear_spec import MEMBERS, GearConfigError, GearPairSpec

if TYPE_CHECKING:  # both import the numba kernels: loaded only when a check runs
    from gear_twin_sim.dynamics.rig_model import RigModel
    from gear_twin_sim.gear_config import Pit  # gear_config calls these checks
    from gear_twin_sim.mesh.geometry import MeshGeometry

#: Smallest transverse contact ratio accepted. Below 1, every mesh period holds positions
#: where no tooth pair touches in the transverse plane (the next pair enters only after the
#: previous one has left): the mesh has no stiffness there and quasi-static TE is undefined.
MIN_TRANSVERSE_CONTACT_RATIO = 1.0
#: Slack (m) on the footprint bounds, for vertices written on the bound itself in a file.
POSITION_TOLERANCE_M = 1e-9


def pair_geometry(pair: GearPairSpec, origin: str) -> MeshGeometry:
    """Return mesh.geometry's MeshGeometry of ``pair`` after the contact-ratio check.

    Raises:
        GearConfigError: the pair does not mesh (centre distance, interference, pointed teeth)
            or its transverse contact ratio is below MIN_TRANSVERSE_CONTACT_RATIO, naming
            ``origin``.
    """
    from gear_twin_sim.mesh.geometry import mesh_geometry

    try:
        geometry = mesh_geometry(pair)
    except GearConfigError as exc:
        raise GearConfigError(f'{origin}: {exc}') from None
    ratio = geometry.transverse_contact_ratio
    if not ratio >= MIN_TRANSVERSE_CONTACT_RATIO:
        raise GearConfigError(
            f'{origin}: transverse contact ratio {ratio:.3f} is below '
            f'{MIN_TRANSVERSE_CONTACT_RATIO:g}: the teeth lose contact in every mesh period '
            f'(tip diameters {2e3 * geometry.tip_radius_m[0]:.2f} / '
            f'{2e3 * geometry.tip_radius_m[1]:.2f} mm)')
    return geometry


def active_flank_roll_m(geometry: MeshGeometry, member: int) -> tuple[float, float]:
    """Roll lengths (m) of ``member``'s active flank: start of active profile .. tip.

    The active path runs from s = active_path_m[0] to active_path_m[1] along the line of action
    from T1; the pinion's roll length is s, the gear's is T1T2 - s.
    """
    start, end = geometry.active_path_m
    if member == 0:
        return start, end
    return geometry.line_of_action_m - end, geometry.line_of_action_m - start


def tooth_thickness_m(geometry: MeshGeometry, member: int, roll_m: float) -> float:
    """Transverse tooth thickness (arc, m) of ``member`` at the radius of roll length ``roll_m``.

    ISO 21771: s_y = 2 r_y (psi_b - inv alpha_y), with psi_b the half tooth angle at the base
    circle and cos alpha_y = r_b / r_y, r_y = sqrt(r_b^2 + roll^2).
    """
    rb = geometry.base_radius_m[member]
    radius = math.hypot(rb, roll_m)
    alpha = math.acos(rb / radius)
    return 2.0 * radius * (geometry.base_half_angle_rad[member] - (math.tan(alpha) - alpha))


def check_pit(pit: Pit, geometry: MeshGeometry, origin: str) -> None:
    """Refuse a pit that is not on the active flank, not on the face, or deeper than the tooth.

    A footprint vertex outside the active flank (roll lengths from the start of the active
    profile to the tip) or outside the face (|axial| > b / 2) would describe material that no
    contact line ever meets: the model would silently ignore that part of the pit. A depth of
    at least the tooth thickness at the footprint's outermost radius (where the tooth is
    thinnest) would go through the tooth.

    Raises:
        GearConfigError: naming ``origin`` and the bound that is broken.
    """
    member = MEMBERS.index(pit.member)
    low, high = active_flank_roll_m(geometry, member)
    rolls = [v[0] for v in pit.vertices_roll_axial_m]
    axials = [v[1] for v in pit.vertices_roll_axial_m]
    tol = POSITION_TOLERANCE_M
    if min(rolls) < low - tol or max(rolls) > high + tol:
        raise GearConfigError(
            f'{origin}: pit footprint roll {1e3 * min(rolls):g}..{1e3 * max(rolls):g} mm is '
            f'outside the active flank of the {pit.member} ({1e3 * low:.2f}..{1e3 * high:.2f} '
            f'mm roll length)')
    half_face = 0.5 * geometry.face_width_m
    if max(abs(z) for z in axials) > half_face + tol:
        raise GearConfigError(
            f'{origin}: pit footprint axial {1e3 * min(axials):g}..{1e3 * max(axials):g} mm is '
            f'outside the face (+-{1e3 * half_face:g} mm from its centre)')
    thickness = tooth_thickness_m(geometry, member, max(rolls))
    if pit.max_depth_m >= thickness:
        raise GearConfigError(
            f'{origin}: pit max_depth_m {pit.max_depth_m:g} m is not less than the {pit.member} '
            f'tooth thickness {thickness:.6g} m at the footprint\'s outer edge '
            f'(roll {1e3 * max(rolls):g} mm)')


def check_pits(pits: Iterable[Pit], pair: GearPairSpec, origin: str) -> None:
    """check_pit for every pit of ``pits`` (the i-th named ``origin pit i``)."""
    pits = tuple(pits)
    if not pits:
        return
    geometry = pair_geometry(pair, origin)
    for i, pit in enumerate(pits):
        check_pit(pit, geometry, f'{origin} pit {i}')


def _shaft_groups(rig: RigModel) -> list[set[int]]:
    """Nodes joined by shaft segments (connected components of the beams)."""
    groups: list[set[int]] = []
    for beam in rig.beams:
        joined = {beam.node_i, beam.node_j}
        touching = [g for g in groups if g & joined]
        for g in touching:
            groups.remove(g)
            joined |= g
        groups.append(joined)
    return groups


def check_rig(rig: RigModel, origin: str) -> None:
    """Refuse a rig whose mesh nodes sit on one shaft or on the wrong shafts.

    The pinion and the gear turn on two shafts coupled only through the mesh (and the loop's
    torsional spring): if shaft segments join the two mesh nodes, or a mesh or encoder node is
    not on its own shaft's node list, the mesh deflection and the encoder angles have no
    meaning.

    Raises:
        ValueError (ModelError): naming ``origin`` and the nodes.
    """
    from gear_twin_sim.dynamics.errors import ModelError

    if rig.pinion_node == rig.gear_node:
        raise ModelError(f'{origin}: [mesh] pinion_node and gear_node are both node '
                         f'{rig.pinion_node}: the mesh needs one node on each shaft')
    for group in _shaft_groups(rig):
        if rig.pinion_node in group and rig.gear_node in group:
            raise ModelError(f'{origin}: the mesh nodes {rig.pinion_node} and {rig.gear_node} '
                             f'sit on one shaft (shaft segments join nodes {sorted(group)})')
    shafts = {'pinion': set(rig.pinion_shaft_nodes), 'gear': set(rig.gear_shaft_nodes)}
    if shafts['pinion'] & shafts['gear']:
        raise ModelError(f'{origin}: [shaft_nodes] pinion and gear share nodes '
                         f'{sorted(shafts["pinion"] & shafts["gear"])}')
    for name, node, table in (('pinion', rig.pinion_node, 'mesh'),
                              ('gear', rig.gear_node, 'mesh'),
                              ('pinion', rig.pinion_encoder_node, 'encoders'),
                              ('gear', rig.gear_encoder_node, 'encoders')):
        if node not in shafts[name]:
            raise ModelError(f'{origin}: [{table}] {name}_node {node} is not on the {name} '
                             f'shaft (nodes {sorted(shafts[name])})')


def load_rig(path: str | Path | None = None) -> RigModel:
    """dynamics.rig_model.load_rig_model(path) followed by check_rig.

    Raises:
        ValueError (ModelError): the file cannot be read, a value is wrong, or the check fails.
    """
    from gear_twin_sim.dynamics.rig_model import DEFAULT_RIG_NAME, load_rig_model

    rig = load_rig_model(path)
    check_rig(rig, DEFAULT_RIG_NAME if path is None else str(path))
    return rig


#: Largest share of the pinion torque that the rigid-body inertial torque of a speed profile
#: may take (see check_profile_acceleration).
MAX_INERTIAL_TORQUE_SHARE = 0.5


def rigid_inertia_kg_m2(rig: RigModel, ratio: float) -> float:
    """The rig's rigid-body inertia referred to the pinion shaft, J = R^T M R (kg m^2).

    R is a unit pinion rotation with the gear shaft at -1/ratio (dynamics.assembly.rigid_body_mode).
    """
    from gear_twin_sim.dynamics.assembly import rigid_body_mode

    assembly = rig.assembly()
    mode = rigid_body_mode(assembly.n_dofs, rig.pinion_shaft_nodes, rig.gear_shaft_nodes,
                           ratio)
    return float(mode @ assembly.mass @ mode)


def check_profile_acceleration(profile: Iterable[tuple[float, float]], inertia_kg_m2: float,
                               torque_nm: float, origin: str) -> None:
    """Refuse a speed profile whose acceleration would reverse the torque in the mesh.

    In a run-up the motor supplies the torque J alpha that accelerates the whole rig
    (docs/dynamic_model.md 3a); part of it flows through the test mesh on top of the loop
    torque T. Kept below half of T, the mesh stays loaded on its working flanks whatever the
    split between the mesh and the loop spring; a steeper ramp (a step in the profile) could
    unload or reverse the mesh, which the model (working flanks only, no back-flank contact)
    cannot represent.

    Raises:
        ValueError (ScenarioError): naming the segment, its acceleration and the shortest ramp.
    """
    points = list(profile)
    limit = MAX_INERTIAL_TORQUE_SHARE * torque_nm / inertia_kg_m2  # rad/s^2
    for i in range(1, len(points)):
        (t0, f0), (t1, f1) = points[i - 1], points[i]
        alpha = 2.0 * math.pi * abs(f1 - f0) / (t1 - t0)
        if alpha > limit:
            shortest = 2.0 * math.pi * abs(f1 - f0) / limit
            where = f'{origin}: ' if origin else ''
            raise ScenarioError(
                f'{where}[operating_point] speed_profile: point {i}: {f0:g} -> {f1:g} Hz in '
                f'{t1 - t0:g} s ({alpha:.3g} rad/s^2) needs an inertial torque of '
                f'{inertia_kg_m2 * alpha:.3g} N m, more than {MAX_INERTIAL_TORQUE_SHARE:g} of '
                f'the pinion torque {torque_nm:g} N m (the mesh could unload); ramp over at '
                f'least {shortest:.3g} s')


#: Lowest pinion speed per N m of pinion torque at which the twin's encoders can follow the
#: shafts (Hz per N m): below it the vibration of the mesh modes after a change in the number
#: of teeth in contact turns a shaft briefly backwards, which the single-channel encoder model
#: refuses. Measured on the default rig (gear-twin-sim simulate --speed-hz F --duration 0.6):
#: stage 7 (183.35 N m) fails at 1.1 Hz and runs at 1.2 Hz, stage 10 (372.7 N m) fails at
#: 2.0 Hz and runs at 2.5 Hz, i.e. about 1.2 Hz x T / 183.35 N m; 1.3 Hz leaves a margin.
LOWEST_SPEED_HZ_PER_NM = 1.3 / 183.35


def check_scenario_speed(scenario: Any, name: str = 'speed_hz') -> None:
    """`check_lowest_speed` of a scenario: its constant speed or its profile's lowest point.

    Raises:
        ValueError (ScenarioError): as check_lowest_speed.
    """
    op = scenario.operating_point
    lowest = min((f for _, f in op.speed_profile), default=op.pinion_speed_hz)
    check_lowest_speed(lowest, op.torque_nm(),
                       'the lowest pinion speed' if op.speed_profile else name)


def check_lowest_speed(lowest_hz: float, torque_nm: float, name: str = 'pinion speed') -> None:
    """Refuse a run whose lowest pinion speed is below what the encoders can follow at its load.

    Raises:
        ValueError (ScenarioError): naming the speed, the load and the lowest workable speed.
    """
    floor = LOWEST_SPEED_HZ_PER_NM * torque_nm
    if lowest_hz < floor:
        raise ScenarioError(
            f'{name} {lowest_hz:g} Hz is below what the twin can run at {torque_nm:g} N m '
            f'(about {floor:.2g} Hz): slower, the vibration of the mesh modes turns a shaft '
            'briefly backwards, which the encoder model cannot represent (docs/topics.md)')

