"""A free-floating unit square: elasticity with no supports and no load.

For zero-energy-mode detection (``meshverify modes``): the stiffness matrix of a sound
discretisation has exactly three zero eigenvalues here (two translations and one rotation, the
rigid-body modes of plane elasticity); any further (near-)zero mode is spurious, e.g. the
hourglass/checkerboard modes of direct nodal integration (Belytschko et al. 2000; Chen et al. 2001).
There are no boundary conditions, no body force and no exact solution, so a static solve is
singular: ``meshverify run`` is meaningless for this problem and refuses it (``free_floating``).
"""

from __future__ import annotations

from typing import ClassVar

from ..geometry import QuadDomain
from ..problem import Problem, register_problem

__all__ = ["FreeSquare"]


@register_problem
class FreeSquare(Problem):
    name = "free_square"
    description = "Unsupported, unloaded unit square for zero-energy-mode checks (not for `run`)"
    kind = "elasticity"
    analyses = frozenset({"static"})
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 0.3, "plane": "stress"}
    has_exact = False
    free_floating = True
    expected_rates: ClassVar[dict] = {}

    def build_domain(self) -> QuadDomain:
        return QuadDomain.box(0.0, 1.0, 0.0, 1.0)

    def boundary_conditions(self):
        return []
