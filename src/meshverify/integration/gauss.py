"""Gauss integration on background cells (Dolbow & Belytschko 1999).

Cells are a regular grid over the domain's bounding box (cell size = nodal spacing unless
``cells`` per direction is given), shifted by ``offset`` cell sizes against the nodes; each cell
fully inside the domain gets an order x order Gauss rule, each cell cut by the boundary is
clipped to the domain (shapely), split into triangles and given a collapsed Gauss rule of the
same degree. Boundary integrals use ``order`` Gauss points on sub-segments of the exact curves.
Circular supports never align with cells, so the rule is not exact for RK shape functions; the
linear patch test fails by a small amount that shrinks with the order.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import shapely

from ..geometry import Domain, _triangle_rule, gauss_legendre_01
from ..nodes import NodeSet
from ..schema import Option
from . import Scheme, register_scheme
from .rule import BoundaryOperators, ExplicitOperators, IntegrationRule, Operators, ShapeFn

__all__ = ["gauss_points", "gauss_rule", "gauss_explicit"]


def gauss_points(
    domain: Domain, cell_size: tuple[float, float], order: int, offset: float = 0.0
) -> tuple[np.ndarray, np.ndarray, int]:
    """Points (q, 2), weights (q,) and the number of cells of the clipped background grid."""
    x0, y0, x1, y1 = domain.bbox
    hx, hy = cell_size
    ox, oy = (offset % 1.0) * hx, (offset % 1.0) * hy
    gx = x0 - (hx - ox if ox > 0 else 0.0) + hx * np.arange(int(np.ceil((x1 - x0) / hx - 1e-9)) + 2)
    gy = y0 - (hy - oy if oy > 0 else 0.0) + hy * np.arange(int(np.ceil((y1 - y0) / hy - 1e-9)) + 2)
    gx, gy = gx[gx < x1 - 1e-12 * hx], gy[gy < y1 - 1e-12 * hy]
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    lo = np.column_stack([X.ravel(), Y.ravel()])
    boxes = shapely.box(lo[:, 0], lo[:, 1], lo[:, 0] + hx, lo[:, 1] + hy)
    shape = domain.shape
    shapely.prepare(shape)
    inside = shapely.contains(shape, boxes)
    g, gw = gauss_legendre_01(order)
    S, T = np.meshgrid(g, g, indexing="ij")
    W = np.outer(gw, gw).ravel() * hx * hy
    full = lo[inside]
    pts = [(full[:, None, :] + np.column_stack([S.ravel() * hx, T.ravel() * hy])[None]).reshape(-1, 2)]
    wts = [np.tile(W, len(full))]
    cut = boxes[~inside]
    cut = cut[shapely.intersects(shape, cut)]
    clipped = shapely.intersection(cut, shape)
    clipped = clipped[shapely.area(clipped) > 1e-14 * hx * hy]
    tris = shapely.get_parts(shapely.get_parts(shapely.constrained_delaunay_triangles(clipped)))
    tris = tris[shapely.area(tris) > 0]
    if len(tris):
        c = shapely.get_coordinates(shapely.get_exterior_ring(tris)).reshape(len(tris), 4, 2)[:, :3]
        xi, eta, w = _triangle_rule(order)
        e1, e2 = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
        det = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        pts.append((c[:, None, 0] + xi[None, :, None] * e1[:, None] + eta[None, :, None] * e2[:, None]).reshape(-1, 2))
        wts.append((det[:, None] * w[None]).ravel())
    return np.vstack(pts), np.concatenate(wts), int(inside.sum() + len(clipped))


def gauss_rule(
    domain: Domain,
    nodes: NodeSet,
    shape_fn: ShapeFn,
    order: int = 4,
    cells: int | None = None,
    offset: float = 0.0,
    cell_size: float | None = None,
    background: str = "auto",
) -> IntegrationRule:
    """Gauss operators. ``background``: "grid" (regular cells over the bounding box, clipped),
    "mesh" (the cells of the domain's mapped grid at the nodal spacing, exact geometry: they
    follow graded node layouts such as the plate with a hole), or "auto" (mesh where the domain
    has one and no cells/offset/cell_size are asked for)."""
    x0, y0, x1, y1 = domain.bbox
    if cell_size:
        size = (cell_size, cell_size)
    elif cells:
        size = ((x1 - x0) / cells, (y1 - y0) / cells)
    else:
        size = (nodes.spacing, nodes.spacing)
    mapped = None
    if background == "mesh" or (background == "auto" and not (cells or offset or cell_size)):
        mapped = domain.cell_quadrature(nodes.spacing, order)
    if mapped is not None:
        pts, wts, n_cells = mapped
    else:
        pts, wts, n_cells = gauss_points(domain, size, order, offset)
    sh = shape_fn(pts, True)
    Bx, By = sh.gradient_matrices()
    dom = Operators(pts, wts, sh.matrix(), Bx, By)
    boundary = {}
    for name in domain.parts:
        bp, bn, bw = domain.boundary_quadrature(name, min(size), order)
        bs = shape_fn(bp, True)
        bx, by = bs.gradient_matrices()
        boundary[name] = BoundaryOperators(bp, bw, bs.matrix(), bx, by, bn)
    kind = "mesh" if mapped is not None else "grid"
    return IntegrationRule(dom, boundary, {"background": kind, "cells": n_cells, "points": len(pts), "order": order})


def _label(opts: dict) -> str:
    return f"gauss-o{opts.get('order', 4)}" + ("-shift" if opts.get("offset") else "")


def gauss_explicit(domain: Domain, nodes: NodeSet, shape_fn, opts: dict, axisymmetric: bool,
                   D=None) -> ExplicitOperators:
    """Explicit operators at the Gauss points of the background cells, exact RK derivatives; in
    axisymmetry w_q = 2 pi r_q w_q^area and H = Phi / r_q (no Gauss point lies on the axis)."""
    rule = gauss_rule(domain, nodes, shape_fn, opts["order"], opts["cells"] or None, opts["offset"])
    ops = rule.domain
    points = ops.points
    weights = ops.weights * (2.0 * np.pi * points[:, 0] if axisymmetric else 1.0)
    hoop = (sp.diags(1.0 / points[:, 0]) @ ops.Phi).tocsr() if axisymmetric else None
    return ExplicitOperators(points, weights, ops.Phi, ops.Bx, ops.By, hoop, dict(rule.info))


def _points_per_node(opts: dict, dimension: int, n_nodes: float) -> float:
    """order^d Gauss points per background cell, one cell per node unless ``cells`` fixes them."""
    cells = float(opts.get("cells") or 0)
    per_node = 1.0 if not cells else cells**dimension / max(n_nodes, 1.0)
    return float(opts.get("order", 4)) ** dimension * max(per_node, 1.0)


register_scheme(Scheme(
    "gauss",
    build=lambda domain, nodes, shape_fn, opts: gauss_rule(domain, nodes, shape_fn, opts["order"],
                                                           opts["cells"] or None, opts["offset"]),
    description="Gauss points on background cells (Dolbow & Belytschko 1999 for cell misalignment)",
    options={
        "order": Option("int", 4, "Gauss points per direction per cell (gauss)", low=0),
        "cells": Option("int", 0, "background cells per direction (gauss; 0: cell size = spacing)", low=0,
                        low_inclusive=True),
        "offset": Option("float", 0.0, "shift of the background cells in cell sizes (gauss)", low=0.0,
                         low_inclusive=True, high=1.0),
    },
    patch_variants=tuple({"order": order, "offset": offset} for order in range(1, 7) for offset in (0.0, 0.5)),
    explicit=gauss_explicit,
    points_per_node=_points_per_node,
    size_options=("order",),
    bench_options={"order": 2},
    label=_label,
))
