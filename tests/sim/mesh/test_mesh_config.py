"""Gear configuration loading and validation."""

from __future__ import annotations

import math

import pytest

from gear_twin_sim.gear_config import GearConfigError, load_gear_config, load_pits

MINIMAL = """
[gear_pair]
pinion_teeth = 16
gear_teeth = 24
normal_module_m = 4.5e-3
pressure_angle_deg = 20.0
face_width_m = 14.0e-3
profile_shift = [0.1817, 0.1715]
centre_distance_m = 91.5e-3
"""


def test_default_config_is_the_paper_fzg_c_gear():
    config = load_gear_config()
    assert (config.pair.pinion_teeth, config.pair.gear_teeth) == (16, 24)
    assert config.pair.normal_module_m == 4.5e-3
    assert config.pair.pressure_angle_rad == pytest.approx(math.radians(20.0))
    assert config.pair.profile_shift == (0.1817, 0.1715)
    assert config.pair.centre_distance_m == 91.5e-3
    assert config.mesh.foundation == 'weber'
    assert config.pits == ()


def test_paper_pit_is_one_triangle_on_one_pinion_tooth_380_um_deep():
    (pit,) = load_pits('paper', (16, 24))
    assert pit.member == 'pinion'
    assert len(pit.vertices_roll_axial_m) == 3
    assert pit.max_depth_m == pytest.approx(380e-6)


def test_none_pit_spec_gives_no_pits():
    assert load_pits('none') == ()


def test_minimal_file_takes_defaults(tmp_path):
    path = tmp_path / 'gear.toml'
    path.write_text(MINIMAL)
    config = load_gear_config(path)
    assert config.materials[0].poisson_ratio == 0.3
    assert config.pair.helix_angle_rad == 0.0


def test_missing_key_names_the_key(tmp_path):
    path = tmp_path / 'gear.toml'
    path.write_text(MINIMAL.replace('face_width_m = 14.0e-3\n', ''))
    with pytest.raises(GearConfigError, match='face_width_m'):
        load_gear_config(path)


def test_negative_module_is_rejected(tmp_path):
    path = tmp_path / 'gear.toml'
    path.write_text(MINIMAL.replace('4.5e-3', '-4.5e-3'))
    with pytest.raises(GearConfigError, match='normal_module_m'):
        load_gear_config(path)


def test_unknown_foundation_is_rejected(tmp_path):
    path = tmp_path / 'gear.toml'
    path.write_text(MINIMAL + '\n[mesh]\nfoundation = "rubber"\n')
    with pytest.raises(GearConfigError, match='foundation'):
        load_gear_config(path)


def test_invalid_toml_is_reported_with_the_file(tmp_path):
    path = tmp_path / 'gear.toml'
    path.write_text('[gear_pair\n')
    with pytest.raises(GearConfigError, match='not valid TOML'):
        load_gear_config(path)


def test_pit_on_a_missing_tooth_is_rejected(tmp_path):
    path = tmp_path / 'pit.toml'
    path.write_text('[[pits]]\nmember = "pinion"\ntooth = 16\n'
                    'vertices_roll_axial_m = [[0.01, 0.0], [0.012, 0.0], [0.011, 0.002]]\n'
                    'max_depth_m = 1e-4\n')
    with pytest.raises(GearConfigError, match='tooth 16'):
        load_pits(path, (16, 24))


def test_pitch_deviation_needs_one_value_per_tooth(tmp_path):
    path = tmp_path / 'gear.toml'
    path.write_text(MINIMAL + '\n[modifications.pinion]\ncumulative_pitch_deviation_m = [0.0]\n')
    with pytest.raises(GearConfigError, match='one value per tooth'):
        load_gear_config(path)
