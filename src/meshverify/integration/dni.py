"""Direct nodal integration: K = sum_L B^T(x_L) D B(x_L) V_L at the nodes.

V_L is the node's Voronoi volume clipped to the domain. Boundary integrals use the nodal
boundary representation: the nodes on each part with trapezoid weights along the curve. RK
derivatives nearly vanish at the nodes of a regular grid for saw-tooth patterns, so DNI has
spurious low-energy modes and fails the linear patch test (Beissel & Belytschko 1996).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..geometry import Domain
from ..nodes import NodeSet
from . import Scheme, register_scheme
from .cells import cell_geometry, nodal_volumes
from .rule import BoundaryOperators, ExplicitOperators, IntegrationRule, Operators, ShapeFn

__all__ = ["dni_rule", "dni_explicit", "nodal_boundary"]


def nodal_boundary(domain: Domain, nodes: NodeSet, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes on part ``name``: indices sorted along the curve, outward normals (k, 2), and
    trapezoid weights (k,) that sum to the part's length."""
    curve = domain.parts[name]
    idx = nodes.boundary[name]
    t = curve.parameter(nodes.points[idx])
    order = np.argsort(t)
    idx, t = idx[order], t[order]
    ext = np.concatenate([[0.0], t, [1.0]])
    mid = 0.5 * (ext[1:] + ext[:-1])
    mid[0], mid[-1] = 0.0, 1.0
    weights = np.diff(mid) * curve.length
    tan = curve.tangent(t)
    normal = np.column_stack([tan[:, 1], -tan[:, 0]]) / np.linalg.norm(tan, axis=1)[:, None]
    return idx, normal, weights


def dni_rule(domain: Domain, nodes: NodeSet, shape_fn: ShapeFn) -> IntegrationRule:
    sh = shape_fn(nodes.points, True)
    Phi = sh.matrix()
    Bx, By = sh.gradient_matrices()
    dom = Operators(nodes.points, nodes.volumes, Phi, Bx, By)
    boundary = {}
    for name in domain.parts:
        idx, normal, w = nodal_boundary(domain, nodes, name)
        boundary[name] = BoundaryOperators(nodes.points[idx], w, Phi[idx], Bx[idx], By[idx], normal)
    return IntegrationRule(dom, boundary, {"points": len(nodes)})


def dni_explicit(domain: Domain, nodes: NodeSet, shape_fn, opts: dict, axisymmetric: bool,
                 D=None) -> ExplicitOperators:
    """Explicit DNI: the nodes with exact RK derivatives, w_L the Voronoi volume (in axisymmetry
    2 pi int_{Omega_L} r dA, the revolved cell's exact volume: 2 pi R_L A_L would give the nodes on
    the axis no volume); H = Phi / R_L, and on the axis (R_L = 0) the limit u_r / r -> d u_r / dr,
    the row of Bx."""
    x = nodes.points
    sh = shape_fn(x, True)
    Phi = sh.matrix()
    Bx, By = sh.gradient_matrices()
    volumes = nodal_volumes(cell_geometry(domain, nodes), len(x), axisymmetric)
    hoop = None
    on_axis = np.abs(x[:, 0]) <= 1e-9 * nodes.spacing
    if axisymmetric:
        inv_r = np.where(on_axis, 0.0, 1.0 / np.where(on_axis, 1.0, x[:, 0]))
        # u_r / r at the node; on the axis its limit d u_r / dr (u_r(0) = 0 by symmetry)
        hoop = (sp.diags(inv_r) @ Phi + sp.diags(on_axis.astype(float)) @ Bx).tocsr()
    info = {"points": len(x), "on_axis": int(np.sum(on_axis)) if axisymmetric else 0}
    return ExplicitOperators(x.copy(), volumes.copy(), Phi, Bx, By, hoop, info, None, volumes)


register_scheme(Scheme(
    "dni",
    build=lambda domain, nodes, shape_fn, opts: dni_rule(domain, nodes, shape_fn),
    description="direct nodal integration at the nodes (Beissel & Belytschko 1996): fails the patch test",
    explicit=dni_explicit,
    nodal=True,
    consistent=False,
))
