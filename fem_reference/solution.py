"""FemSolution: a finite-element field that can be evaluated (with its gradient) anywhere.

u_h(x) = sum_i U_{e,i} phi_i(F_e^{-1}(x)) on the element e containing x, where F_e is the element
map of the mesh (affine for straight triangles, bilinear for quads, quadratic for the
isoparametric MeshTri2 / MeshQuad2) and phi_i the reference Lagrange basis of the FE element;
grad u_h(x) = sum_i U_{e,i} DF_e^{-T} grad_X phi_i.

Point location is batched (no loop over points or elements): the shared neighbour search
(``meshverify.neighbors.find_pairs``, a compiled cell list) proposes every element whose centroid
lies within the largest centroid-to-node distance of the mesh (an element containing x always
does; about 3.5 candidates per point on a triangulated grid); points not found there (outside a
curved boundary's chords) get candidates from a KD-tree on the centroids (12, then 48 nearest).
For candidate rank r = 0, 1, ... the reference coordinates X = F_e^{-1}(x) of all still unlocated
points are computed at once (Newton on the element map, one step for affine maps) and a point is
located when X lies in the reference element (tolerance 1e-10). Points found in no candidate (on
or slightly outside a curved boundary that the mesh approximates by chords, or in a gap of a
Delaunay mesh) take the candidate with the smallest violation of the reference-element
inequalities: within a violation of 0.5 the element polynomial is extrapolated (accurate to the
element's order for points O(h^2) outside), beyond that X is first projected back into the
reference element.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree
from skfem import Mesh
from skfem.assembly import Dofs
from skfem.element import Element, ElementTriP1

from meshverify.neighbors import CellList
from meshverify.solution import Solution

from .mesh import vertices

__all__ = ["FemSolution"]

#: points per batch in evaluate / gradient (bounds memory at ~1e6 points)
CHUNK = 100_000
#: tolerance of the inside test in reference coordinates
INSIDE_TOL = 1e-10
#: nearest-centroid candidates per point in the KD-tree rounds after the cell-list round
K_ROUNDS = (12, 48)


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
        self._affine = isinstance(self._geo, ElementTriP1)
        self._tri = mesh.t.shape[0] == 3
        self._ref_centre = np.array([1 / 3, 1 / 3]) if self._tri else np.array([0.5, 0.5])
        centroids = mesh.doflocs[:, mesh.t].mean(axis=1)  # (2, nel)
        self._centroids = np.ascontiguousarray(centroids.T)
        #: an element containing x has its centroid within this distance of x (largest centroid-node distance)
        self._reach = float(np.max(np.linalg.norm(self._xg - centroids[:, None, :], axis=0))) * (1 + 1e-9)
        self._tree = cKDTree(self._centroids)
        self._cells = CellList(self._centroids, self._reach)
        self._affine_maps = self._straight_triangle_maps()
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
        t_all, X_all = self.locate(x)
        out = np.empty((self.n_components, len(x)))
        for s in range(0, len(x), CHUNK):  # loop over batches of 1e5 points, not over points
            t, X = t_all[s:s + CHUNK], X_all[:, s:s + CHUNK]
            acc = np.zeros((self.n_components, len(t)))
            for i in range(self._edofs.shape[0]):  # loop over the <= 9 local basis functions
                acc += self._u[:, self._edofs[i, t]] * self.element.lbasis(X, i)[0]
            out[:, s:s + CHUNK] = acc
        return out.T.copy()

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """grad u_h at arbitrary points x (m, 2) -> (m, ncomp, 2), [:, i, j] = d u_i / d x_j.

        grad u_h = sum_i U_i DF^{-T} grad_X phi_i, i.e. d u / d x_j = sum_b (d u / d X_b) (DF^{-1})_{bj}.
        """
        x = np.asarray(x, float).reshape(-1, 2)
        t_all, X_all = self.locate(x)
        out = np.empty((len(x), self.n_components, 2))
        for s in range(0, len(x), CHUNK):
            t, X = t_all[s:s + CHUNK], X_all[:, s:s + CHUNK]
            _, J = self._map(X, t)
            invJ = _inv2(J)  # (2, 2, m): invJ[b, j] = dX_b / dx_j
            dU = np.zeros((self.n_components, 2, len(t)))  # d u_c / d X_b
            for i in range(self._edofs.shape[0]):
                dU += self._u[:, self._edofs[i, t]][:, None, :] * self.element.lbasis(X, i)[1][None, :, :]
            out[s:s + CHUNK] = np.einsum("cbm,bjm->mcj", dU, invJ)
        return out

    def visualisation(self) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
        """Points and one meshio cell block: P1/Q1 the mesh vertices (nv, 2) and "triangle" | "quad"
        cells (nc, 3|4); P2/Q2 every scalar dof location (N, 2) and the quadratic cells "triangle6" |
        "quad9" (nc, 6|9), so ParaView draws the field with its mid-edge (and Q2 centre) values.
        skfem's local dof order (vertices, then edges 01, 12, 20 | 01, 12, 23, 30, then the centre)
        is VTK's order for these cells."""
        if self._edofs.shape[0] == (3 if self._tri else 4):
            return self.nodes, [("triangle" if self._tri else "quad", self.mesh.t.T.copy())]
        from skfem import Basis

        points = Basis(self.mesh, self.element, intorder=1).doflocs.T.copy()
        return points, [("triangle6" if self._tri else "quad9", self._edofs.T.copy())]

    # ---- geometry -----------------------------------------------------------------------
    def _map(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x = F_t(X) (2, m) and DF (2, 2, m), DF[a, b] = d x_a / d X_b, for X (2, m), t (m,)."""
        F = np.zeros((2, X.shape[1]))
        J = np.zeros((2, 2, X.shape[1]))
        for g in range(self._xg.shape[1]):  # loop over the <= 9 geometry nodes of an element
            phi, dphi = self._geo.lbasis(X, g)
            xg = self._xg[:, g, t]  # (2, m)
            F += xg * phi
            J += xg[:, None, :] * dphi[None, :, :]
        return F, J

    def _inverse(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference coordinates X (2, m) of x (m, 2) in elements t (m,), and a converged mask.

        Newton: X <- X + DF(X)^{-1} (x - F(X)) from the reference centre, iterated only on the
        points not yet converged (|dX| < 1e-12); exact after one step for affine maps (also for
        the straight elements of a quadratic mesh, which need a second step to confirm), a few
        steps for bilinear / curved maps. X is kept in [-3, 4] so that far candidates cannot
        overflow; points without convergence after 30 steps are reported as not converged.
        """
        m = len(t)
        X = np.repeat(self._ref_centre[:, None], m, axis=1)
        ok = np.zeros(m, bool)
        active = np.arange(m)
        for _ in range(1 if self._affine else 30):
            F, J = self._map(X[:, active], t[active])
            det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            bad = np.abs(det) < 1e-300
            det = np.where(bad, 1.0, det)
            r = x[active].T - F
            dX = np.stack([(J[1, 1] * r[0] - J[0, 1] * r[1]) / det,
                           (-J[1, 0] * r[0] + J[0, 0] * r[1]) / det])
            X[:, active] = np.clip(X[:, active] + dX, -3.0, 4.0)
            if self._affine:
                ok[active] = ~bad
                break
            done = ~bad & (np.max(np.abs(dX), axis=0) < 1e-12)
            ok[active[done]] = True
            active = active[~done & ~bad]
            if not active.size:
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

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index (m,) and reference coordinates X (2, m) of points x (m, 2).

        The result of the last call is cached (evaluate and gradient at the same points locate
        once)."""
        x = np.asarray(x, float).reshape(-1, 2)
        c = self._cache
        if c is not None and c[0].shape == x.shape and np.array_equal(c[0], x):
            return c[1], c[2]
        t = np.empty(len(x), dtype=np.int64)
        X = np.empty((2, len(x)))
        for s in range(0, len(x), CHUNK):
            t[s:s + CHUNK], X[:, s:s + CHUNK] = self._locate_chunk(x[s:s + CHUNK])
        self._cache = (x.copy(), t, X)
        return t, X

    def _straight_triangle_maps(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(x0 (nel, 2), J^-1 (nel, 2, 2)) of x = x0 + J X when every element is a straight triangle
        (MeshTri1, or MeshTri2 whose mid-edge nodes sit at the edge midpoints: P2 on polygons), for
        the compiled point location; None for quads and curved triangles (Newton on the map)."""
        if not self._tri:
            return None
        xg = self._xg
        if xg.shape[1] == 6:  # skfem's MeshTri2: vertices 0, 1, 2, then the nodes of edges 01, 12, 02
            h = float(np.max(np.abs(xg[:, 1] - xg[:, 0]))) or 1.0
            mids = [(3, 0, 1), (4, 1, 2), (5, 0, 2)]
            if any(np.max(np.abs(xg[:, k] - 0.5 * (xg[:, a] + xg[:, b]))) > 1e-12 * h for k, a, b in mids):
                return None
        elif xg.shape[1] != 3:
            return None
        x0 = xg[:, 0].T.copy()
        J = np.stack([xg[:, 1] - xg[:, 0], xg[:, 2] - xg[:, 0]], axis=2).transpose(1, 0, 2)  # (nel, 2, 2): [a, b]
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        if np.any(np.abs(det) < 1e-300):
            return None
        inv = np.stack([np.stack([J[:, 1, 1], -J[:, 0, 1]], 1), np.stack([-J[:, 1, 0], J[:, 0, 0]], 1)], 1)
        return x0, np.ascontiguousarray(inv / det[:, None, None])

    def _locate_chunk(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = len(x)
        best_t = np.zeros(m, dtype=np.int64)
        best_X = np.zeros((2, m))
        best_v = np.full(m, np.inf)
        cells = self._cells
        if self._affine_maps is not None and cells.usable:  # straight triangles: round 1 compiled, no Newton
            _locate_affine(np.ascontiguousarray(x), cells.lo, cells.r, cells.dims, cells.start, cells.order,
                           *self._affine_maps, INSIDE_TOL, best_t, best_X, best_v)
            return self._kdtree_rounds(x, best_t, best_X, best_v)

        def try_rank(pts: np.ndarray, t: np.ndarray) -> None:
            self._try_candidates(x, pts, t, best_t, best_X, best_v)

        # round 1: every element whose centroid is within reach (cell list), rank by rank
        pairs = self._cells.pairs(x)
        counts = pairs.counts
        for r in range(int(counts.max()) if m else 0):
            pts = np.flatnonzero((counts > r) & (best_v > INSIDE_TOL))
            if not pts.size:
                break
            try_rank(pts, pairs.cols[pairs.indptr[pts] + r])
        return self._kdtree_rounds(x, best_t, best_X, best_v, try_rank)

    def _try_candidates(self, x, pts, t, best_t, best_X, best_v) -> None:
        """Element t[k] for point pts[k]: keep it where its violation beats the best so far."""
        X, ok = self._inverse(x[pts], t)
        v = np.where(ok, self._violation(X), np.inf)
        better = v < best_v[pts]
        idx = pts[better]
        best_v[idx], best_t[idx], best_X[:, idx] = v[better], t[better], X[:, better]

    def _kdtree_rounds(self, x, best_t, best_X, best_v, try_rank=None):
        """Later rounds: nearest centroids for the few points outside every element (curved
        boundaries, Delaunay gaps), then the projection of far points; returns (t, X)."""
        nel = self._xg.shape[2]
        if try_rank is None:
            def try_rank(pts: np.ndarray, t: np.ndarray) -> None:
                self._try_candidates(x, pts, t, best_t, best_X, best_v)
        todo = np.flatnonzero(best_v > INSIDE_TOL)
        start = 0
        for k in (min(k, nel) for k in K_ROUNDS):
            if not todo.size or k <= start:
                break
            _, cand = self._tree.query(x[todo], k=k)
            cand = cand.reshape(len(todo), k)
            for r in range(start, k):  # loop over candidate ranks, each rank batched over all points
                sel = np.flatnonzero(best_v[todo] > INSIDE_TOL)
                if not sel.size:
                    break
                try_rank(todo[sel], cand[sel, r])
            todo = todo[best_v[todo] > INSIDE_TOL]
            start = k
        far = best_v > 0.5
        if far.any():
            best_X[:, far] = self._project(best_X[:, far])
        return best_t, best_X


def _inv2(J: np.ndarray) -> np.ndarray:
    """Inverse of stacked 2x2 matrices J (2, 2, m)."""
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    return np.stack([np.stack([J[1, 1], -J[0, 1]]), np.stack([-J[1, 0], J[0, 0]])]) / det


@njit(parallel=True, cache=True)
def _locate_affine(x, lo, r, dims, start, order, x0, inv, tol, best_t, best_X, best_v):
    """Per point i (in parallel): X = J_e^-1 (x_i - x0_e) for the elements e whose centroids are
    binned (cell list of cell size r: ``start``/``order``) in the 3 x 3 cells around x_i, until one
    contains it (violation <= tol); else the element of least violation. An element containing x_i
    has its centroid within r of it, so it is among them."""
    for i in prange(len(x)):
        bv = np.inf
        c0 = min(max(int((x[i, 0] - lo[0]) / r), 0), dims[0] - 1)
        c1 = min(max(int((x[i, 1] - lo[1]) / r), 0), dims[1] - 1)
        done = False
        for a in range(max(c0 - 1, 0), min(c0 + 2, dims[0])):
            if done:
                break
            for b in range(max(c1 - 1, 0), min(c1 + 2, dims[1])):
                if done:
                    break
                c = a * dims[1] + b
                for q in range(start[c], start[c + 1]):
                    e = order[q]
                    dx, dy = x[i, 0] - x0[e, 0], x[i, 1] - x0[e, 1]
                    X0 = inv[e, 0, 0] * dx + inv[e, 0, 1] * dy
                    X1 = inv[e, 1, 0] * dx + inv[e, 1, 1] * dy
                    v = max(-X0, -X1, X0 + X1 - 1.0, 0.0)
                    if v < bv:
                        bv = v
                        best_t[i] = e
                        best_X[0, i] = X0
                        best_X[1, i] = X1
                        if v <= tol:
                            done = True
                            break
        best_v[i] = bv
