"""The one kind of result every method returns: a field that can be evaluated anywhere."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

__all__ = ["Solution"]


class Solution(ABC):
    """A discrete solution u_h.

    Galerkin methods (FEM, RKPM) evaluate u_h and grad u_h at any point of the domain; particle
    methods (SPH, PD) return their particle values and may interpolate. Shapes:
    ``nodes`` (n, 2); ``values`` (n, ncomp) nodal coefficients or particle values;
    ``evaluate(x)`` (m, ncomp); ``gradient(x)`` (m, ncomp, 2) with [:, i, j] = d u_i / d x_j.
    """

    method: str
    n_components: int

    @property
    @abstractmethod
    def nodes(self) -> np.ndarray: ...

    @property
    @abstractmethod
    def values(self) -> np.ndarray: ...

    @property
    def n_dof(self) -> int:
        return int(self.values.size)

    @abstractmethod
    def evaluate(self, x: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def gradient(self, x: np.ndarray) -> np.ndarray: ...

    def evaluate_and_gradient(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both at once; methods whose evaluation shares work between the two override this."""
        return self.evaluate(x), self.gradient(x)

    def visualisation(self) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
        """Points (p, 2) and meshio cell blocks for fields.vtu; default: the nodes as vertices."""
        n = len(self.nodes)
        return self.nodes, [("vertex", np.arange(n).reshape(-1, 1))]
