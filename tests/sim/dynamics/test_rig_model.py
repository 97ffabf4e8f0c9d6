"""The rig file: the packaged FZG structure loads, and bad files fail with a named error."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.dynamics.rig_model import load_rig_model, rig_model_from_dict


def test_packaged_fzg_rig_has_the_papers_six_node_layout() -> None:
    rig = load_rig_model()
    assert (rig.pinion_node, rig.gear_node) == (2, 5)
    assert (rig.pinion_encoder_node, rig.gear_encoder_node) == (3, 6)  # shaft free ends
    assert [b.length_m for b in rig.beams] == pytest.approx([0.05] * 4)
    asm = rig.assembly()
    assert asm.n_dofs == 36
    np.testing.assert_allclose(asm.mass, asm.mass.T)
    np.testing.assert_allclose(asm.stiffness, asm.stiffness.T, atol=1e-6)
    assert np.all(np.linalg.eigvalsh(asm.mass) > 0.0)


def test_rig_file_with_a_node_out_of_range_is_rejected() -> None:
    doc = copy.deepcopy(dict(load_rig_model().source))
    doc['bearings'][0]['node'] = 9
    with pytest.raises(ModelError, match=r'bearings\[0\].*node'):
        rig_model_from_dict(doc, 'test rig')


def test_rig_file_without_dynamics_table_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / 'rig.toml'
    path.write_text('[material]\nyoung_pa = 2e11\npoisson = 0.3\ndensity_kg_m3 = 7850\n')
    with pytest.raises(ModelError, match='nodes'):
        load_rig_model(path)
    with pytest.raises(ModelError, match='cannot read'):
        load_rig_model(tmp_path / 'missing.toml')
