"""Assembly of the global mass, constant stiffness and gyroscopic matrices (M, K_c, G)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from gear_twin_sim.dynamics.elements import DOFS_PER_NODE
from gear_twin_sim.dynamics.errors import ModelError


class Element(Protocol):
    """What the assembly needs of an element: a name, its DOFs and its (K, M).

    An element of a spinning body also has ``gyroscopic()``: its G per unit spin about +z.
    """

    name: str

    def dofs(self) -> np.ndarray: ...

    def matrices(self) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class Assembly:
    """Global M, K_c and G of a set of elements on ``n_nodes`` six-DOF nodes.

    Args:
        elements: the elements.
        n_nodes: number of nodes.
        node_spin: spin speed of each node's body about +z per unit reference speed
            (None: every node spins at the reference speed; a node left out does not spin).

    Attributes:
        gyroscopic: skew G1 such that the gyroscopic force is -Omega G1 x' at the reference
            spin speed Omega (rad/s): each element's G times its nodes' spin.
    """

    elements: Sequence[Element]
    n_nodes: int = 6
    node_spin: Mapping[int, float] | None = None
    mass: np.ndarray = field(init=False, repr=False)
    stiffness: np.ndarray = field(init=False, repr=False)
    gyroscopic: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = [e.name for e in self.elements]
        if len(set(names)) != len(names):
            raise ModelError(f'element names must be unique, got {names}')
        n = self.n_dofs
        self.mass = np.zeros((n, n))
        self.stiffness = np.zeros((n, n))
        for element in self.elements:
            idx = element.dofs()
            if idx.max() >= n:
                raise ModelError(f'element {element.name} uses a node beyond node {self.n_nodes}')
            k, m = element.matrices()
            self.stiffness[np.ix_(idx, idx)] += k
            self.mass[np.ix_(idx, idx)] += m
        self.set_spin(self.node_spin)

    def set_spin(self, node_spin: Mapping[int, float] | None) -> None:
        """Set the spin of every node (as ``node_spin`` of the constructor) and rebuild G1.

        Raises:
            ModelError: a spinning element joins nodes of different spin.
        """
        self.node_spin = None if node_spin is None else dict(node_spin)
        n = self.n_dofs
        self.gyroscopic = np.zeros((n, n))
        for element in self.elements:
            matrix = getattr(element, 'gyroscopic', None)
            if matrix is None:
                continue
            idx = element.dofs()
            nodes = sorted({int(i) // DOFS_PER_NODE + 1 for i in idx})
            if self.node_spin is None:
                spins = {1.0}
            else:
                spins = {float(self.node_spin.get(node, 0.0)) for node in nodes}
            if len(spins) != 1:
                raise ModelError(f'element {element.name} joins nodes {nodes} of different '
                                 f'spin {sorted(spins)}')
            self.gyroscopic[np.ix_(idx, idx)] += spins.pop() * matrix()

    @property
    def n_dofs(self) -> int:
        """Number of DOFs (6 per node)."""
        return DOFS_PER_NODE * self.n_nodes

    def element_stiffness(self, name: str) -> np.ndarray:
        """Return the global-size stiffness matrix of one element (for strain-energy shares)."""
        for element in self.elements:
            if element.name == name:
                n = self.n_dofs
                out = np.zeros((n, n))
                idx = element.dofs()
                out[np.ix_(idx, idx)] = element.matrices()[0]
                return out
        raise ModelError(f'no element named {name!r}')

    def stiff_element_names(self) -> list[str]:
        """Return the names of the elements that have stiffness."""
        return [e.name for e in self.elements if np.any(e.matrices()[0])]


def rigid_body_mode(n_dofs: int, pinion_nodes: tuple[int, ...], gear_nodes: tuple[int, ...],
                    ratio: float) -> np.ndarray:
    """Return R: the DOF pattern of a unit rigid pinion rotation (gear shaft -1/ratio about z).

    Used for Fe2 = -M R theta_r'' (Eq. 3), the inertial load of an unsteady rigid-body speed.
    """
    mode = np.zeros(n_dofs)
    for node in pinion_nodes:
        mode[DOFS_PER_NODE * (node - 1) + 5] = 1.0
    for node in gear_nodes:
        mode[DOFS_PER_NODE * (node - 1) + 5] = -1.0 / ratio
    return mode
