"""FemSolution: a finite-element field that can be evaluated (with its gradient) anywhere.

u_h(x) = sum_i U_{e,i} phi_i(F_e^{-1}(x)) on the element e containing x, where F_e is the element
map of the mesh (affine for straight triangles, bilinear for quads, quadratic for the
isoparametric MeshTri2 / MeshQuad2) and phi_i the reference Lagrange basis of the FE element;
grad u_h(x) = sum_i U_{e,i} DF_e^{-T} grad_X phi_i.

Point location is batched (no loop over points or elements): a KD-tree on the element centroids
proposes k candidate elements per point; for candidate rank r = 0, 1, ... the reference
coordinates X = F_e^{-1}(x) of all still unlocated points are computed at once (Newton on the
element map, one step for affine maps) and a point is located when X lies in the reference
element (tolerance 1e-10). Points found in no candidate (on or slightly outside a curved
boundary that the mesh approximates by chords, or in a gap of a Delaunay mesh) take the
candidate with the smallest violation of the reference-element inequalities: within a
violation of 0.5 the element polynomial is extrapolated (accurate to the element's order for
points O(h^2) outside), beyond that X is first projected back into the reference element.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from meshverify.solution import Solution
from scipy.spatial import cKDTree
from skfem import Mesh
from skfem.assembly import Dofs
from skfem.element import Element

from .mesh import vertices

__all__ = ["FemSolution"]

#: points per batch in evaluate / gradient (bounds memory at ~1e6 points)
CHUNK = 100_000
#: tolerance of the inside test in reference coordinates
INSIDE_TOL = 1e-10
#: candidates per point in the first and second search round
K_FIRST, K_SECOND = 8, 48


class FemSolution(Solution):
    """A solved FE field on a skfem mesh.

    Parameters: ``mesh`` (skfem Mesh, linear or quadratic), ``element`` (scalar skfem Element of
    the FE space, e.g. ElementTriP2()), ``coefficients`` (N,) for the whole (vector) space with
    skfem's interleaved numbering dof = ncomp * scalar_dof + component, ``n_components``,
    ``element_name`` ("P1" | "P2" | "Q1" | "Q2"), ``info`` (dict of solver facts).
    """

    method = "fem"

    def __init__(self, mesh: Mesh, element: Element, coefficients: np.ndarray, n_components: int,
                 element_name: str, info: dict[str, Any] | None = None):
        self.mesh = mesh
        self.element = element
        self.element_name = element_name
        self.n_components = int(n_components)
        self.coefficients = np.asarray(coefficients, float)
        self.info = dict(info or {})
        dofs = Dofs(mesh, element)
        #: scalar element dofs (nloc, nel)
        self._edofs = dofs.element_dofs
        n_scalar = dofs.N
        if self.coefficients.size != n_scalar * self.n_components:
            raise ValueError(f"{self.coefficients.size} coefficients for {n_scalar} x {self.n_components} dofs")
        #: per-component coefficients on the scalar dofs (ncomp, N_scalar)
        self._u = self.coefficients.reshape(n_scalar, self.n_components).T
        self._nodal = dofs.nodal_dofs[0]
        # geometry: element map F_e(X) = sum_g xg_g phi^geo_g(X)
        self._geo = mesh.elem()
        self._xg = mesh.doflocs[:, mesh.dofs.element_dofs]  # (2, ngeo, nel)
        self._affine = type(self._geo).__name__ == "ElementTriP1"
        self._tri = mesh.t.shape[0] == 3
        self._ref_centre = np.array([1 / 3, 1 / 3]) if self._tri else np.array([0.5, 0.5])
        self._tree = cKDTree(mesh.doflocs[:, mesh.t].mean(axis=1).T)
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    # ---- Solution interface -------------------------------------------------------------
    @property
    def nodes(self) -> np.ndarray:
        """Mesh vertices (nv, 2)."""
        return vertices(self.mesh)

    @property
    def values(self) -> np.ndarray:
        """Nodal values at the vertices (nv, ncomp) (for P2/Q2 the vertex dofs)."""
        return self._u[:, self._nodal].T.copy()

    @property
    def n_dof(self) -> int:
        """Number of unknowns of the FE space (all dofs, Dirichlet ones included)."""
        return int(self.coefficients.size)

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """u_h at arbitrary points x (m, 2) -> (m, ncomp)."""
        x = np.asarray(x, float).reshape(-1, 2)
        out = np.empty((len(x), self.n_components))
        for s in range(0, len(x), CHUNK):  # loop over batches of 1e5 points, not over points
            xs = x[s:s + CHUNK]
            t, X = self._locate(xs)
            phi = np.stack([self.element.lbasis(X, i)[0] for i in range(self._edofs.shape[0])])  # (nloc, m)
            U = self._u[:, self._edofs[:, t]]  # (ncomp, nloc, m)
            out[s:s + CHUNK] = np.einsum("cim,im->mc", U, phi)
        return out

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """grad u_h at arbitrary points x (m, 2) -> (m, ncomp, 2), [:, i, j] = d u_i / d x_j."""
        x = np.asarray(x, float).reshape(-1, 2)
        out = np.empty((len(x), self.n_components, 2))
        for s in range(0, len(x), CHUNK):
            xs = x[s:s + CHUNK]
            t, X = self._locate(xs)
            _, J = self._map(X, t)
            invJ = _inv2(J)  # (2, 2, m): invJ[b, j] = dX_b / dx_j
            dphi = np.stack([self.element.lbasis(X, i)[1] for i in range(self._edofs.shape[0])])  # (nloc, 2, m)
            gphi = np.einsum("ibm,bjm->ijm", dphi, invJ)
            U = self._u[:, self._edofs[:, t]]
            out[s:s + CHUNK] = np.einsum("cim,ijm->mcj", U, gphi)
        return out

    def visualisation(self) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
        """Mesh vertices (nv, 2) and one meshio cell block ("triangle" | "quad", (nc, 3|4))."""
        return self.nodes, [("triangle" if self._tri else "quad", self.mesh.t.T.copy())]

    # ---- geometry -----------------------------------------------------------------------
    def _map(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x = F_t(X) (2, m) and DF (2, 2, m), DF[a, b] = d x_a / d X_b, for X (2, m), t (m,)."""
        xg = self._xg[:, :, t]  # (2, ngeo, m)
        phis = [self._geo.lbasis(X, g) for g in range(xg.shape[1])]
        phi = np.stack([p[0] for p in phis])  # (ngeo, m)
        dphi = np.stack([p[1] for p in phis])  # (ngeo, 2, m)
        return np.einsum("agm,gm->am", xg, phi), np.einsum("agm,gbm->abm", xg, dphi)

    def _inverse(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference coordinates X (2, m) of x (m, 2) in elements t (m,), and a converged mask.

        Newton: X <- X + DF(X)^{-1} (x - F(X)), from the reference centre; exact after one step
        for affine maps, a few steps for bilinear / quadratic maps. X is kept in [-3, 4] so that
        far candidates cannot overflow.
        """
        X = np.repeat(self._ref_centre[:, None], len(t), axis=1)
        ok = np.ones(len(t), bool)
        for it in range(1 if self._affine else 25):
            F, J = self._map(X, t)
            det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            bad = np.abs(det) < 1e-300
            det = np.where(bad, 1.0, det)
            r = x.T - F
            dX = np.stack([(J[1, 1] * r[0] - J[0, 1] * r[1]) / det,
                           (-J[1, 0] * r[0] + J[0, 0] * r[1]) / det])
            X = np.clip(X + dX, -3.0, 4.0)
            step = np.max(np.abs(dX), axis=0)
            ok = ~bad & (step < 1e-12)
            if self._affine or ok.all():
                ok = ~bad
                break
        return X, ok

    def _violation(self, X: np.ndarray) -> np.ndarray:
        """How far X (2, m) lies outside the reference element, (m,); 0 inside."""
        if self._tri:
            v = np.maximum.reduce([-X[0], -X[1], X[0] + X[1] - 1.0])
        else:
            v = np.maximum.reduce([-X[0], -X[1], X[0] - 1.0, X[1] - 1.0])
        return np.maximum(v, 0.0)

    def _project(self, X: np.ndarray) -> np.ndarray:
        """Approximate projection of X (2, m) into the reference element."""
        X = np.clip(X, 0.0, 1.0)
        if self._tri:
            excess = np.maximum(X[0] + X[1] - 1.0, 0.0)
            X = np.clip(X - 0.5 * excess, 0.0, 1.0)
        return X

    def _locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index (m,) and reference coordinates (2, m) of points x (m, 2)."""
        c = self._cache
        if c is not None and c[0].shape == x.shape and np.array_equal(c[0], x):
            return c[1], c[2]
        m, nel = len(x), self._xg.shape[2]
        best_t = np.zeros(m, dtype=np.int64)
        best_X = np.zeros((2, m))
        best_v = np.full(m, np.inf)
        todo = np.arange(m)
        start = 0
        for k in (min(K_FIRST, nel), min(K_SECOND, nel)):
            if not todo.size or k <= start:
                break
            _, cand = self._tree.query(x[todo], k=k)
            cand = cand.reshape(len(todo), k)
            # loop over candidate ranks (at most K_SECOND), each rank batched over all points
            for r in range(start, k):
                if not todo.size:
                    break
                sel = np.flatnonzero(best_v[todo] > INSIDE_TOL)
                pts = todo[sel]
                if not pts.size:
                    break
                t = cand[sel, r]
                X, ok = self._inverse(x[pts], t)
                v = np.where(ok, self._violation(X), np.inf)
                better = v < best_v[pts]
                idx = pts[better]
                best_v[idx], best_t[idx], best_X[:, idx] = v[better], t[better], X[:, better]
            keep = best_v[todo] > INSIDE_TOL
            todo = todo[keep]
            start = k
        far = best_v > 0.5
        if far.any():
            best_X[:, far] = self._project(best_X[:, far])
        self._cache = (x.copy(), best_t, best_X)
        return best_t, best_X


def _inv2(J: np.ndarray) -> np.ndarray:
    """Inverse of stacked 2x2 matrices J (2, 2, m)."""
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    return np.stack([np.stack([J[1, 1], -J[0, 1]]), np.stack([-J[1, 0], J[0, 0]])]) / det
