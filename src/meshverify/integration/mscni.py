"""Modified SCNI (Puso, Chen, Zywicz & Elmer 2008): SCNI plus sub-cell stabilisation.

K = K_scni + alpha sum_L sum_s A_Ls (B_Ls - B~_L)^T D (B_Ls - B~_L): each Voronoi cell is split
into sub-cells (triangles node-edge), whose smoothed gradients B_Ls differ from the cell's B~_L
exactly for the saw-tooth patterns that SCNI integrates to zero energy; the linear patch test
still passes because B_Ls = B~_L for linear fields. The operators are those of ``scni_rule``
(static) and ``scni_explicit`` (explicit: a linear stiffness K_stab) with ``stabilization = alpha``;
points per node 3 in the size estimate (the sub-cells).
"""

from __future__ import annotations

from ..schema import Option
from . import Scheme, register_scheme
from .scni import scni_explicit, scni_rule

__all__: list[str] = []

register_scheme(Scheme(
    "mscni",
    build=lambda domain, nodes, shape_fn, opts: scni_rule(domain, nodes, shape_fn, n_edge=opts["basis"] + 1,
                                                          stabilization=opts["stabilization"]),
    description="modified SCNI: SCNI plus sub-cell stabilisation alpha (Puso et al. 2008)",
    options={"stabilization": Option("float", 1.0, "sub-cell stabilisation alpha of modified SCNI (mscni)",
                                     low=0.0)},
    explicit=lambda domain, nodes, shape_fn, opts, axisymmetric, D: scni_explicit(
        domain, nodes, shape_fn, opts["basis"] + 1, axisymmetric, opts["stabilization"] or None, D),
    nodal=True,
    points_per_node=lambda opts, dimension, n_nodes: 3.0,
    bench_options={"stabilization": 0.01},
))
