"""Stabilized conforming nodal integration (Chen, Wu, Yoon & You 2001).

Strains are smoothed over each node's Voronoi cell Omega_L (area A_L) clipped to the domain:

    b~_Ii(x_L) = (1/A_L) oint_{Gamma_L} phi_I(x) n_i(x) dGamma,   K = sum_L B~_L^T D B~_L A_L,

with the contour integral done by ``n_edge`` Gauss points on every cell edge. Each edge is
computed once from canonically ordered, snapped end points, so the two cells that share it see
bit-identical points with opposite normals and the cells tile the domain exactly: that is what
makes the linear patch test pass to round-off on any node set. Boundary integrals (tractions,
Nitsche terms) use exactly the boundary edges' points and weights, with the smoothed gradient of
the cell that owns each edge.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import shapely

from ..geometry import Domain, gauss_legendre_01
from ..nodes import NodeSet, voronoi_cells
from ..rk.shape import RKShape
from . import Scheme, register_scheme
from .rule import BoundaryOperators, IntegrationRule, Operators

__all__ = ["scni_rule", "cell_edges"]


def cell_edges(cells: list, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Unique edges of the clipped Voronoi cells.

    Returns vertices (nv, 2), edges (ne, 2) vertex ids (canonical: first < second), and the
    incidence: cell index (k,), edge index (k,), sign (k,) = +1 where the cell runs the edge in
    canonical direction counter-clockwise (outward normal = canonical normal), -1 otherwise.
    """
    polys = shapely.orient_polygons(np.asarray(cells, dtype=object))  # exteriors counter-clockwise
    parts, cell_of_part = shapely.get_parts(polys, return_index=True)
    parts_is_poly = shapely.get_type_id(parts) == 3
    parts, cell_of_part = parts[parts_is_poly], cell_of_part[parts_is_poly]
    rings = shapely.get_exterior_ring(parts)
    coords, ring_of = shapely.get_coordinates(rings, return_index=True)
    # snap to a grid far below the spacing so that shared vertices get identical ids
    tol = 1e-9 * spacing
    keys = np.round(coords / tol).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    vertices = coords[first]
    same_ring = ring_of[1:] == ring_of[:-1]
    va, vb = inverse[:-1][same_ring], inverse[1:][same_ring]
    cell = cell_of_part[ring_of[:-1][same_ring]]
    keep = va != vb
    va, vb, cell = va[keep], vb[keep], cell[keep]
    lo, hi = np.minimum(va, vb), np.maximum(va, vb)
    sign = np.where(va < vb, 1.0, -1.0)
    edges, edge_of = np.unique(np.column_stack([lo, hi]), axis=0, return_inverse=True)
    return vertices, edges, cell, edge_of.ravel(), sign


def scni_rule(
    domain: Domain,
    nodes: NodeSet,
    shape_fn: Callable[[np.ndarray, bool], RKShape],
    n_edge: int = 2,
    stabilization: float | None = None,
) -> IntegrationRule:
    """SCNI operators; with ``stabilization = alpha`` also the sub-cell terms of modified SCNI
    (see ``_subcell_stabilization``)."""
    n = len(nodes)
    polys, areas = voronoi_cells(nodes.points, domain)
    if np.any(areas <= 0):
        bad = int(np.flatnonzero(areas <= 0)[0])
        raise ValueError(f"node {bad} at {nodes.points[bad]} has an empty Voronoi cell in the domain")
    vertices, edges, inc_cell, inc_edge, inc_sign = cell_edges(polys, nodes.spacing)
    p0, p1 = vertices[edges[:, 0]], vertices[edges[:, 1]]
    d = p1 - p0
    length = np.linalg.norm(d, axis=1)
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / length[:, None]  # canonical direction's right normal
    g, gw = gauss_legendre_01(n_edge)
    ne = len(edges)
    pts = (p0[:, None, :] + g[None, :, None] * d[:, None, :]).reshape(-1, 2)
    w = (length[:, None] * gw[None, :]).ravel()
    Phi_e = shape_fn(pts, False).matrix()  # (ne * n_edge, n)
    # smoothing: B~x = S_x Phi_e with S_x[L, q] = sign n_x w_q / A_L over the incident edges' points
    rows = np.repeat(inc_cell, n_edge)
    q = (inc_edge[:, None] * n_edge + np.arange(n_edge)[None, :]).ravel()
    sgn = np.repeat(inc_sign, n_edge)
    scale = sgn * w[q] / areas[rows]
    Sx = sp.csr_matrix((scale * normal[q // n_edge, 0], (rows, q)), shape=(n, ne * n_edge))
    Sy = sp.csr_matrix((scale * normal[q // n_edge, 1], (rows, q)), shape=(n, ne * n_edge))
    Bx, By = (Sx @ Phi_e).tocsr(), (Sy @ Phi_e).tocsr()
    Phi_nodes = shape_fn(nodes.points, False).matrix()
    dom = Operators(nodes.points, areas, Phi_nodes, Bx, By)

    # boundary edges: incident to one cell only
    count = np.bincount(inc_edge, minlength=ne)
    b_inc = np.flatnonzero(count[inc_edge] == 1)
    b_edge, b_cell, b_sign = inc_edge[b_inc], inc_cell[b_inc], inc_sign[b_inc]
    mid = 0.5 * (p0[b_edge] + p1[b_edge])
    dist = np.column_stack([domain.part_distance(name, mid) for name in domain.parts])
    part_of = np.argmin(dist, axis=1)
    boundary = {}
    for k, name in enumerate(domain.parts):
        sel = part_of == k
        e, c, s = b_edge[sel], b_cell[sel], b_sign[sel]
        qq = (e[:, None] * n_edge + np.arange(n_edge)[None, :]).ravel()
        cc = np.repeat(c, n_edge)
        nrm = np.repeat(s, n_edge)[:, None] * normal[qq // n_edge]
        boundary[name] = BoundaryOperators(pts[qq], w[qq], Phi_e[qq], Bx[cc], By[cc], nrm)
    info = {"points": n, "edges": ne, "edge_points": n_edge}
    stab = None
    if stabilization:
        stab, n_sub = _subcell_stabilization(
            nodes.points, vertices, edges, inc_cell, inc_edge, inc_sign, pts, w, normal, Phi_e, Bx, By, areas,
            shape_fn, n_edge, stabilization,
        )
        info.update(subcells=n_sub, stabilization=stabilization)
    return IntegrationRule(dom, boundary, info, stab, smoothing=(Sx, Sy, pts))


def _subcell_stabilization(x_nodes, vertices, edges, inc_cell, inc_edge, inc_sign, pts, w, normal, Phi_e,
                           Bx, By, areas, shape_fn, n_edge, alpha):
    """Modified SCNI (Puso, Chen, Zywicz & Elmer 2008): each cell L is split into triangles
    S = (x_L, a, b), one per cell edge a -> b; the strain smoothed over S,
    b~_S = (1/A_S) oint_{dS} phi n, enters K_stab = alpha sum_S (B~_S - B~_L)^T D (B~_S - B~_L) A_S.
    Linear fields have B~_S = B~_L exactly, so the patch test still passes; saw-tooth patterns
    that B~_L misses show up in the sub-cells. Triangles of (nearly) zero area (a boundary node
    on its own edge) are skipped."""
    n = len(x_nodes)
    # oriented edge a -> b of each incidence (counter-clockwise for its cell)
    va = np.where(inc_sign > 0, edges[inc_edge, 0], edges[inc_edge, 1])
    vb = np.where(inc_sign > 0, edges[inc_edge, 1], edges[inc_edge, 0])
    xl = x_nodes[inc_cell]
    A_S = 0.5 * ((vertices[va, 0] - xl[:, 0]) * (vertices[vb, 1] - xl[:, 1])
                 - (vertices[va, 1] - xl[:, 1]) * (vertices[vb, 0] - xl[:, 0]))
    ok = np.abs(A_S) > 1e-10 * areas[inc_cell]
    va, vb, cell, edge, sign, A_S = va[ok], vb[ok], inc_cell[ok], inc_edge[ok], inc_sign[ok], A_S[ok]
    nS = len(A_S)
    # spokes x_L -> v for every (cell, vertex) used, integrated once each
    spoke_keys, spoke_of = np.unique(
        np.concatenate([np.column_stack([cell, va]), np.column_stack([cell, vb])]), axis=0, return_inverse=True
    )
    spoke_of = spoke_of.ravel()
    ia, ib = spoke_of[:nS], spoke_of[nS:]
    p0 = x_nodes[spoke_keys[:, 0]]
    d = vertices[spoke_keys[:, 1]] - p0
    length = np.linalg.norm(d, axis=1)
    nrm = np.column_stack([d[:, 1], -d[:, 0]]) / np.maximum(length, 1e-300)[:, None]
    g, gw = gauss_legendre_01(n_edge)
    sp_pts = (p0[:, None, :] + g[None, :, None] * d[:, None, :]).reshape(-1, 2)
    sp_w = (length[:, None] * gw[None, :]).ravel()
    Phi_s = shape_fn(sp_pts, False).matrix()
    ns_ = len(spoke_keys)
    k = np.arange(n_edge)
    # rows S; columns: edge points (sign n w) and spoke points (+J(L, a), -J(L, b))
    qe = (edge[:, None] * n_edge + k).ravel()
    qa = (ia[:, None] * n_edge + k).ravel()
    qb = (ib[:, None] * n_edge + k).ravel()
    rows = np.repeat(np.arange(nS), n_edge)
    inv = 1.0 / A_S[rows]
    ops = []
    for c in range(2):
        Te = sp.csr_matrix((np.repeat(sign, n_edge) * normal[qe // n_edge, c] * w[qe] * inv, (rows, qe)),
                           shape=(nS, len(pts)))
        Ts = sp.csr_matrix((np.concatenate([nrm[qa // n_edge, c] * sp_w[qa] * inv,
                                            -nrm[qb // n_edge, c] * sp_w[qb] * inv]),
                            (np.concatenate([rows, rows]), np.concatenate([qa, qb]))), shape=(nS, ns_ * n_edge))
        ops.append((Te @ Phi_e + Ts @ Phi_s).tocsr())
    dBx = (ops[0] - Bx[cell]).tocsr()
    dBy = (ops[1] - By[cell]).tocsr()
    centroid = (x_nodes[cell] + vertices[va] + vertices[vb]) / 3.0
    empty = sp.csr_matrix((nS, n))
    return Operators(centroid, alpha * np.abs(A_S), empty, dBx, dBy), nS


register_scheme(Scheme(
    "scni",
    build=lambda domain, nodes, shape_fn, opts: scni_rule(domain, nodes, shape_fn, n_edge=opts["basis"] + 1),
    description="stabilized conforming nodal integration, strain smoothed over Voronoi cells (Chen et al. 2001)",
))
