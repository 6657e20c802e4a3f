"""Cook's membrane: a tapered panel clamped on one side and sheared on the other (Cook 1974).

Quadrilateral with vertices (0, 0), (48, 44), (48, 60), (0, 44) (parts: bottom (0,0)->(48,44),
right (48,44)->(48,60), top (48,60)->(0,44), left (0,44)->(0,0)). The left edge is clamped
(u = 0); the right edge, of length 16, carries a uniform vertical shear traction (0, F/16), total
force F; top and bottom are traction free. Linear elasticity, plane stress, E = 1, nu = 1/3, unit
thickness. No closed-form solution (``has_exact = False``); the quantity of interest is the vertical
displacement u_y at the middle of the loaded edge (48, 52).

References: R. D. Cook 1974, "Improved two-dimensional finite element", J. Struct. Div. ASCE 100;
Zienkiewicz & Taylor 2000, "The Finite Element Method", vol. 1. ``REFERENCE_UY`` is the value the
methods are measured against: fem_reference's own Richardson extrapolation of P2 and Q2 sequences
(``fem_reference.cooks_reference``: n x n grids up to 256 (P2) and 512 (Q2), observed order 1.35
from the corner singularities; P2 and Q2 extrapolate to 23.96774 within 2e-6). The published
23.96 (``PUBLISHED_UY``) is the same value rounded; tests/test_fem_reference.py re-checks both.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..geometry import QuadDomain
from ..problem import BoundaryCondition, Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["CooksMembrane", "REFERENCE_UY", "VERTICES"]

#: u_y at (48, 52) for F = 1, E = 1, nu = 1/3, plane stress (scaled linearly with F / E)
REFERENCE_UY = 23.9677
PUBLISHED_UY = 23.96
REFERENCE_SOURCE = ("fem_reference.cooks_reference: Richardson extrapolation of P2/Q2 refinement "
                    "(P2 to 256^2: 23.967741, Q2 to 512^2: 23.967741); published value 23.96")

VERTICES = ((0.0, 0.0), (48.0, 44.0), (48.0, 60.0), (0.0, 44.0))
LOADED_EDGE_LENGTH = 16.0


@register_problem
class CooksMembrane(Problem):
    name = "cooks_membrane"
    description = "Cook's membrane: clamped tapered panel under end shear; u_y at (48, 52)"
    kind = "elasticity"
    #: the parameters below, as typed attributes (set by Problem.__init__)
    F: float

    parameters: ClassVar[dict[str, Option]] = {
        "F": Option("float", 1.0, "total vertical shear force on the right edge (per unit thickness)"),
    }
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 1.0 / 3.0, "plane": "stress"}
    has_exact = False
    expected_rates: ClassVar[dict] = {}

    def build_domain(self) -> QuadDomain:
        return QuadDomain(VERTICES)

    def boundary_conditions(self):
        F = float(self.F)

        def clamp(x):
            return np.zeros((len(x), 2))

        def shear(x, normal):
            t = np.zeros((len(x), 2))
            t[:, 1] = F / LOADED_EDGE_LENGTH
            return t

        def free(x, normal):
            return np.zeros((len(x), 2))

        return [
            BoundaryCondition("left", "dirichlet", clamp),
            BoundaryCondition("right", "neumann", shear),
            BoundaryCondition("top", "neumann", free),
            BoundaryCondition("bottom", "neumann", free),
        ]

    def quantities(self) -> list[Quantity]:
        point = np.array([[48.0, 52.0]])
        # linear problem: the reference (F = 1, E = 1) scales with F / E; nu is fixed by the benchmark
        ref = REFERENCE_UY * float(self.F) / float(self.material.E)
        return [
            Quantity(
                "uy_mid_right",
                ref,
                lambda sol: float(sol.evaluate(point)[0, 1]),
                "u_y at the middle of the loaded edge (48, 52)",
                REFERENCE_SOURCE + (
                    "" if np.isclose(self.material.nu, 1 / 3) and self.material.plane == "stress"
                    else "; NOTE: the reference is for nu = 1/3, plane stress, not this material"),
            )
        ]
