"""The one kind of result every method returns: a field that can be evaluated anywhere."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = ["Solution", "SmoothedGradient"]


@dataclass(frozen=True)
class SmoothedGradient:
    """A smoothed nodal integration's own gradients (SCNI, MSCNI; Chen et al. 2001): per smoothing
    cell L of area A_L, grad~ u_h(L) = (1/A_L) oint_{dOmega_L} u_h n dGamma.

    ``areas`` (n,); ``grad_h`` (n, ncomp, 2) the smoothed gradients of u_h; ``Sx``, ``Sy`` (n, q)
    the smoothing applied to any field f from its values at the cells' edge quadrature
    ``points`` (q, 2): grad~ f(L) = (Sx @ f(points), Sy @ f(points)) [L]."""

    areas: np.ndarray
    grad_h: np.ndarray
    Sx: sp.csr_matrix
    Sy: sp.csr_matrix
    points: np.ndarray


class Solution(ABC):
    """A discrete solution u_h.

    Galerkin methods (FEM, RKPM) evaluate u_h and grad u_h at any point of the domain; particle
    methods (SPH, PD) return their particle values and may interpolate. Shapes:
    ``nodes`` (n, 2); ``values`` (n, ncomp) nodal coefficients or particle values;
    ``evaluate(x)`` (m, ncomp); ``gradient(x)`` (m, ncomp, 2) with [:, i, j] = d u_i / d x_j.
    """

    method: str
    n_components: int
    #: optional parts, empty unless a method gives them (explicit and particle runs): fields name ->
    #: (n, ...) nodal/particle arrays, history name -> (n_samples,) time series, frames (t, point
    #: data) snapshots, info: facts for result.json's "dynamics" (steps, dt, energy drift, ...)
    fields: Mapping[str, np.ndarray] = MappingProxyType({})
    history: Mapping[str, np.ndarray] = MappingProxyType({})
    frames: list[tuple[float, dict[str, np.ndarray]]] | tuple = ()
    info: Mapping[str, Any] = MappingProxyType({})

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

    def smoothed_gradient(self) -> SmoothedGradient | None:
        """The scheme's own smoothed gradients where it has them (the norm ``energy_smoothed``)."""
        return None

    def evaluate_and_gradient(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both at once; methods whose evaluation shares work between the two override this."""
        return self.evaluate(x), self.gradient(x)

    def visualisation(self) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
        """Points (p, 2) and meshio cell blocks for fields.vtu; default: the nodes as vertices."""
        n = len(self.nodes)
        return self.nodes, [("vertex", np.arange(n).reshape(-1, 1))]


class ParticleSolution(Solution):
    """Particle values of SPH or peridynamics.

    ``x`` (n, dim) reference positions of the particles that carry the solution (body particles),
    ``u`` (n, ncomp) displacements; ``fields``: name -> (n, ...) particle fields (velocity,
    stress, density, damage, dilatation, grad_u); ``history``: name -> (n_samples,) time series of
    an explicit run; ``frames``: (t, point_data) snapshots for a time series file; ``info``: facts
    of the run that go into result.json under "dynamics" (steps, dt, energy drift...). Off the
    particles, u is interpolated linearly (Delaunay in 2D and 3D, piecewise linear in 1D, a local linear
    least-squares fit outside the hull) and grad u from the ``grad_u`` field the same way.
    """

    def __init__(self, method: str, x: np.ndarray, u: np.ndarray, fields: dict[str, np.ndarray] | None = None,
                 history: dict[str, np.ndarray] | None = None,
                 frames: list[tuple[float, dict[str, np.ndarray]]] | None = None, info: dict | None = None):
        self.method = method
        self._x = np.asarray(x, float)
        self._u = np.asarray(u, float).reshape(len(self._x), -1)
        self.n_components = self._u.shape[1]
        self.fields = dict(fields or {})
        self.history = dict(history or {})
        self.frames = list(frames or [])
        #: facts of the run for the result record (e.g. steps, dt, energy drift of an explicit run)
        self.info = dict(info or {})

    @property
    def nodes(self) -> np.ndarray:
        return self._x

    @property
    def values(self) -> np.ndarray:
        return self._u

    @property
    def dim(self) -> int:
        return self._x.shape[1]

    def _interpolate(self, data: np.ndarray, x: np.ndarray) -> np.ndarray:
        flat = data.reshape(len(self._x), -1)
        x = np.asarray(x, float)[:, : self.dim]
        if self.dim == 1:
            order = np.argsort(self._x[:, 0])
            out = np.column_stack([np.interp(x[:, 0], self._x[order, 0], c[order]) for c in flat.T])
        else:
            from scipy.interpolate import LinearNDInterpolator

            out = LinearNDInterpolator(self._x, flat)(x)
            bad = ~np.isfinite(out).all(axis=1)
            if bad.any():
                out[bad] = self._extrapolate(flat, x[bad])
        return out.reshape((len(x),) + data.shape[1:])

    def _extrapolate(self, flat: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Values at points outside the particles' hull (the material surface lies half a spacing
        beyond the outer particles): a linear least-squares fit u ~ a + B (X - x) over the
        3 (dim + 1) nearest particles, exact for linear fields, instead of the nearest particle's
        value (which is off by dx/2 times the gradient). flat (n, k) -> (m, k)."""
        from scipy.spatial import cKDTree

        k = min(len(self._x), 3 * (self.dim + 1))
        _, idx = cKDTree(self._x).query(x, k=k)
        idx = np.asarray(idx).reshape(len(x), k)
        A = np.concatenate([np.ones((len(x), k, 1)), self._x[idx] - x[:, None, :]], axis=2)  # (m, k, dim + 1)
        AtA = np.einsum("mki,mkj->mij", A, A)
        Atf = np.einsum("mki,mkc->mic", A, flat[idx])
        return np.linalg.solve(AtA, Atf)[:, 0, :]  # the constant term: the fit's value at x

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        return self._interpolate(self._u, x)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        if "grad_u" not in self.fields:
            from .errors import MeshverifyError

            raise MeshverifyError(f"method {self.method!r} gives no displacement gradient here: the h1 and energy "
                                  "norms need one; ask for outputs.norms = ['l2', 'nodal'] instead")
        return self._interpolate(self.fields["grad_u"], x)
