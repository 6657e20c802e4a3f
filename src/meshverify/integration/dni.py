"""Direct nodal integration: K = sum_L B^T(x_L) D B(x_L) V_L at the nodes.

V_L is the node's Voronoi volume clipped to the domain. Boundary integrals use the nodal
boundary representation: the nodes on each part with trapezoid weights along the curve. RK
derivatives nearly vanish at the nodes of a regular grid for saw-tooth patterns, so DNI has
spurious low-energy modes and fails the linear patch test (Beissel & Belytschko 1996).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..geometry import Domain
from ..nodes import NodeSet
from ..rk.shape import RKShape
from . import Scheme, register_scheme
from .rule import BoundaryOperators, IntegrationRule, Operators

__all__ = ["dni_rule", "nodal_boundary"]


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


def dni_rule(domain: Domain, nodes: NodeSet, shape_fn: Callable[[np.ndarray, bool], RKShape]) -> IntegrationRule:
    sh = shape_fn(nodes.points, True)
    Phi = sh.matrix()
    Bx, By = sh.gradient_matrices()
    dom = Operators(nodes.points, nodes.volumes, Phi, Bx, By)
    boundary = {}
    for name in domain.parts:
        idx, normal, w = nodal_boundary(domain, nodes, name)
        boundary[name] = BoundaryOperators(nodes.points[idx], w, Phi[idx], Bx[idx], By[idx], normal)
    return IntegrationRule(dom, boundary, {"points": len(nodes)})


register_scheme(Scheme(
    "dni",
    build=lambda domain, nodes, shape_fn, opts: dni_rule(domain, nodes, shape_fn),
    description="direct nodal integration at the nodes (Beissel & Belytschko 1996): fails the patch test",
))
