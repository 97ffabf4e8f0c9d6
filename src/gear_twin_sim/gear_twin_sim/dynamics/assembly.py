"""Assembly of the global mass and constant stiffness matrices (M and K_c of Eq. 3-4)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from gear_twin_sim.dynamics.elements import DOFS_PER_NODE
from gear_twin_sim.dynamics.errors import ModelError


class Element(Protocol):
    """What the assembly needs of an element: a name, its DOFs and its (K, M)."""

    name: str

    def dofs(self) -> np.ndarray: ...

    def matrices(self) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class Assembly:
    """Global M and K_c of a set of elements on ``n_nodes`` six-DOF nodes."""

    elements: Sequence[Element]
    n_nodes: int = 6
    mass: np.ndarray = field(init=False, repr=False)
    stiffness: np.ndarray = field(init=False, repr=False)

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
