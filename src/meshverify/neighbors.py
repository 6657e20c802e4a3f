"""The one neighbour search: point-node pairs within a support radius, as a CSR pair list.

A compiled cell list (numba, parallel over points): nodes are binned in cells of the largest
radius r, each point scans the 3^d cells around its own, counts its pairs, then fills them (two
passes, so no resizing), sorted by node index within each point. Linear in m + n + pairs; on the
Timoshenko beam's norm quadrature (6.2e5 points, 7.7e6 pairs) it takes a tenth of the
scipy.spatial.cKDTree.sparse_distance_matrix + argsort it replaces. cKDTree remains for periodic
boxes and for layouts so sparse that the cell grid would exceed ``MAX_CELLS_PER_NODE`` cells per
node (a few far-away nodes). ``CellList`` keeps the binned nodes for repeated queries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

__all__ = ["PairList", "find_pairs", "CellList"]


@dataclass(frozen=True)
class PairList:
    """Pairs (point i, node I) with |x_i - x_I| < a_I, grouped by point (CSR).

    indptr: (m + 1,), the pairs of point i are ``indptr[i]:indptr[i+1]``; rows: (nnz,) point
    index of each pair; cols: (nnz,) node index; dist: (nnz,) distance |x_i - x_I|.
    """

    indptr: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    dist: np.ndarray
    n_points: int
    n_nodes: int

    @property
    def counts(self) -> np.ndarray:
        """Neighbours per point, (m,)."""
        return np.diff(self.indptr)


#: the cell list is used while its grid has at most this many cells per node
MAX_CELLS_PER_NODE = 8


class CellList:
    """Nodes (n, d), d <= 3, binned once in cells of the largest radius, for repeated queries.

    ``pairs(points)`` is ``find_pairs(points, nodes, radius)``; a point outside the nodes' box is
    scanned from the nearest boundary cell (every node within reach of it lies there). ``usable``
    is False where the grid would have more than ``MAX_CELLS_PER_NODE`` cells per node (a few
    far-away nodes) or the radius is not positive: ``pairs`` then falls back to cKDTree."""

    def __init__(self, nodes: np.ndarray, radius: float | np.ndarray):
        self.nodes = np.ascontiguousarray(np.atleast_2d(np.asarray(nodes, float)))
        self.radius = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, float), (len(self.nodes),)))
        n, d = self.nodes.shape
        self.usable = False
        if n == 0 or d > 3:
            return
        r = float(self.radius.max())
        lo, hi = self.nodes.min(axis=0), self.nodes.max(axis=0)
        if not (r > 0.0 and np.isfinite(r) and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return
        dims = np.floor((hi - lo) / r).astype(np.int64) + 1
        if float(np.prod(dims.astype(float))) > MAX_CELLS_PER_NODE * n + 64:
            return
        self.usable = True
        self.lo, self.r, self.dims = lo, r, dims
        self.uniform = bool(self.radius.min() == self.radius.max())
        self.start, self.order = _bin_nodes(self.nodes, lo, r, dims)

    def pairs(self, points: np.ndarray) -> PairList:
        points = np.ascontiguousarray(np.atleast_2d(np.asarray(points, float)))
        m, n = len(points), len(self.nodes)
        if not self.usable or m == 0 or points.shape[1] != self.nodes.shape[1]:
            return _find_pairs_kdtree(points, self.nodes, self.radius, None)
        args = (points, self.nodes, self.radius, self.uniform, self.lo, self.r, self.dims, self.start, self.order)
        counts = np.zeros(m, np.int64)
        _scan(*args, counts, counts, np.empty(0, np.int64), np.empty(0), False)
        indptr = np.zeros(m + 1, np.int64)
        np.cumsum(counts, out=indptr[1:])
        cols, dist = np.empty(indptr[-1], np.int64), np.empty(indptr[-1])
        _scan(*args, counts, indptr, cols, dist, True)
        rows = np.repeat(np.arange(m, dtype=np.int64), counts)
        return PairList(indptr, rows, cols, dist, m, n)


def find_pairs(points: np.ndarray, nodes: np.ndarray, radius: float | np.ndarray,
               boxsize: tuple[float, ...] | None = None) -> PairList:
    """All pairs with |x_i - x_I| <= radius_I (a scalar or one radius per node, shape (n,)).

    points: (m, d) evaluation points; nodes: (n, d). Pairs are grouped by point (CSR), nodes in
    increasing index within a point; pairs at exactly the support radius carry zero weight in
    every window. ``boxsize``: periodic box [0, L_k) per axis (points are wrapped into it;
    distances are minimum-image).
    """
    if boxsize is not None:
        points = np.atleast_2d(np.asarray(points, float))
        nodes = np.atleast_2d(np.asarray(nodes, float))
        radius_arr = np.broadcast_to(np.asarray(radius, float), (len(nodes),))
        return _find_pairs_kdtree(points, nodes, radius_arr, boxsize)
    return CellList(nodes, radius).pairs(points)


@njit(cache=True)
def _cell_of(x, lo, r, dims):
    c = 0
    for k in range(len(dims)):
        ck = min(max(int((x[k] - lo[k]) / r), 0), dims[k] - 1)
        c = c * dims[k] + ck
    return c


@njit(cache=True)
def _bin_nodes(nodes, lo, r, dims):
    """Nodes sorted by cell (counting sort): cell c holds order[start[c]:start[c + 1]]."""
    n_cells = 1
    for k in range(len(dims)):
        n_cells *= dims[k]
    cell = np.empty(len(nodes), np.int64)
    start = np.zeros(n_cells + 1, np.int64)
    for J in range(len(nodes)):
        cell[J] = _cell_of(nodes[J], lo, r, dims)
        start[cell[J] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(len(nodes), np.int64)
    for J in range(len(nodes)):  # increasing J within a cell
        order[fill[cell[J]]] = J
        fill[cell[J]] += 1
    return start, order


@njit(parallel=True, cache=True)
def _scan(points, nodes, radius, uniform, lo, r, dims, start, order, counts, indptr, cols, dist, fill):
    """Pass 1 (fill False): counts[i] = pairs of point i. Pass 2: cols/dist of point i at indptr[i],
    sorted by node index (insertion sort over the point's few pairs)."""
    d = points.shape[1]
    r2 = r * r
    for i in prange(len(points)):
        x = points[i]
        lo_c = np.empty(d, np.int64)
        hi_c = np.empty(d, np.int64)
        for k in range(d):
            ck = min(max(int((x[k] - lo[k]) / r), 0), dims[k] - 1)
            lo_c[k] = max(ck - 1, 0)
            hi_c[k] = min(ck + 1, dims[k] - 1)
        cnt = 0
        base = indptr[i] if fill else 0
        c0 = lo_c[0]
        while c0 <= hi_c[0]:
            c1 = lo_c[1] if d > 1 else 0
            c1_end = hi_c[1] if d > 1 else 0
            while c1 <= c1_end:
                c2 = lo_c[2] if d > 2 else 0
                c2_end = hi_c[2] if d > 2 else 0
                while c2 <= c2_end:
                    c = c0
                    if d > 1:
                        c = c * dims[1] + c1
                    if d > 2:
                        c = c * dims[2] + c2
                    for q in range(start[c], start[c + 1]):
                        J = order[q]
                        s2 = 0.0
                        for k in range(d):
                            t = x[k] - nodes[J, k]
                            s2 += t * t
                        if s2 <= r2:
                            dd = np.sqrt(s2)
                            if uniform or dd < radius[J]:
                                if fill:
                                    cols[base + cnt] = J
                                    dist[base + cnt] = dd
                                cnt += 1
                    c2 += 1
                c1 += 1
            c0 += 1
        if fill:
            for a in range(base + 1, base + cnt):  # nodes in increasing index
                J, dd = cols[a], dist[a]
                b = a - 1
                while b >= base and cols[b] > J:
                    cols[b + 1], dist[b + 1] = cols[b], dist[b]
                    b -= 1
                cols[b + 1], dist[b + 1] = J, dd
        else:
            counts[i] = cnt


def _find_pairs_kdtree(points, nodes, radius_arr, boxsize) -> PairList:
    """find_pairs through cKDTree (periodic boxes, very sparse layouts, d > 3)."""
    r_max = float(radius_arr.max()) if len(radius_arr) else 0.0
    if boxsize is not None:
        box = np.asarray(boxsize, float)
        points, nodes = np.mod(points, box), np.mod(nodes, box)
        tp, tn = cKDTree(points, boxsize=box), cKDTree(nodes, boxsize=box)
    else:
        tp, tn = cKDTree(points), cKDTree(nodes)
    sdm = tp.sparse_distance_matrix(tn, r_max, output_type="ndarray")
    rows, cols, dist = sdm["i"], sdm["j"], sdm["v"]
    if len(radius_arr) and radius_arr.min() < r_max:  # per-node radii: keep the pairs inside each node's own support
        keep = dist < radius_arr[cols]
        rows, cols, dist = rows[keep], cols[keep], dist[keep]
    order = np.lexsort((cols, rows))
    rows, cols, dist = rows[order].astype(np.int64), cols[order].astype(np.int64), dist[order]
    indptr = np.zeros(len(points) + 1, np.int64)
    indptr[1:] = np.cumsum(np.bincount(rows, minlength=len(points)))
    return PairList(indptr, rows, cols, dist, len(points), len(nodes))
