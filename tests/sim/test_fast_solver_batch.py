"""A batch of simulations gives each member the results of its own run."""

from __future__ import annotations

import numpy as np
import pytest

from gear_twin_sim.dynamics.batch import BatchSimulation
from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.simulation import Simulation, SimulationConfig

CONFIGS = [SimulationConfig(load_stage=7, pinion_speed_hz=30.0, pit='paper'),
           SimulationConfig(load_stage=5, pinion_speed_hz=20.0),
           SimulationConfig(load_stage=7, speed_profile=((0.0, 10.0), (0.05, 20.0)))]


def test_a_batch_gives_each_member_its_own_run():
    batch = BatchSimulation(CONFIGS, threads=2)
    parts = [batch.advance(0.01), batch.advance(0.015)]
    for m, config in enumerate(CONFIGS):
        alone = Simulation(config)
        one = [alone.advance(0.01), alone.advance(0.015)]
        for mine, ref in zip((p[m] for p in parts), one, strict=True):
            np.testing.assert_allclose(mine.true_te.te_rad, ref.true_te.te_rad, rtol=1e-12,
                                       atol=1e-18)
            for wheel in ('pinion', 'gear'):
                np.testing.assert_array_equal(mine.edges[wheel].edge_ticks,
                                              ref.edges[wheel].edge_ticks)
    assert [c.operating_point.pinion_speed_hz for c in batch.rig_configs()] == [30.0, 20.0, 10.0]


def test_an_empty_batch_is_refused():
    with pytest.raises(ModelError, match='at least one'):
        BatchSimulation([])
