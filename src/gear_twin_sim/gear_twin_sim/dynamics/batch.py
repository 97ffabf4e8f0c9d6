"""Several simulations advanced together in one process, their compiled loops in parallel.

`BatchSimulation(configs).advance(duration_s)` advances every member by the same simulated
time and returns one `SimChunk` each, the same as each member's own `Simulation.advance`
(every member keeps its own state, encoders and chunking: a member's steps, edges and TE do
not depend on the batch it runs in). The members run on a pool of threads: the fast solver's
compiled loops (cell groups and the step loop) release the GIL, so on N cores up to N members
integrate at once; the Python and numpy parts of a chunk (encoders, results) interleave.
The pool has numba's thread count (``numba.set_num_threads``; a process pool's worker sets it
to its share of the cores), one thread when that is 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from gear_twin_sim.dynamics.errors import ModelError
from gear_twin_sim.simulation import SimChunk, Simulation, SimulationConfig


def _threads() -> int:
    try:
        import numba

        return max(1, int(numba.get_num_threads()))
    except (ImportError, ValueError):
        return 1


class BatchSimulation:
    """N simulations advanced together (see the module docstring).

    Args:
        configs: one SimulationConfig per member (any mix of scenarios and solvers).
        threads: worker threads (None: numba's thread count).

    Raises:
        ModelError: no configuration, or a member's own ModelError.
    """

    def __init__(self, configs: Sequence[SimulationConfig], threads: int | None = None) -> None:
        if not configs:
            raise ModelError('a batch needs at least one simulation configuration')
        #: the members, in the order of ``configs``
        self.simulations = [Simulation(c) for c in configs]
        self.threads = max(1, min(int(threads or _threads()), len(self.simulations)))

    def __len__(self) -> int:
        """Number of members."""
        return len(self.simulations)

    def advance(self, duration_s: float) -> list[SimChunk]:
        """Advance every member by ``duration_s`` (as `Simulation.advance`); chunks in order.

        Raises:
            ModelError: duration negative or not finite.
            SolverError: a member's contact loop failed to converge.
        """
        if self.threads == 1:
            return [sim.advance(duration_s) for sim in self.simulations]
        with ThreadPoolExecutor(max_workers=self.threads) as pool:
            return list(pool.map(lambda sim: sim.advance(duration_s), self.simulations))

    def rig_configs(self) -> list:
        """Each member's latched rig configuration (`Simulation.rig_config`)."""
        return [sim.rig_config() for sim in self.simulations]
