"""Poisson on the unit square with a smooth solution that has no symmetry, mixed boundary data.

    u(x, y) = exp(x) sin(2 y) + x^2 y,
    grad u  = (exp(x) sin(2 y) + 2 x y,  2 exp(x) cos(2 y) + x^2),
    f = -lap u = 3 exp(x) sin(2 y) - 2 y.

Dirichlet data u = u_exact on ``left`` (x = 0) and ``bottom`` (y = 0); Neumann data, the exact flux
grad u . n, on ``right`` (x = 1) and ``top`` (y = 1). The solution is neither symmetric nor
antisymmetric about any line of the square and is not in any finite polynomial space, so element-level
superconvergence cannot flatter the rates (method of manufactured solutions: Roache 2002,
"Code verification by the method of manufactured solutions", J. Fluids Eng. 124).
"""

from __future__ import annotations

import numpy as np

from ..geometry import QuadDomain
from ..problem import Problem, register_problem

__all__ = ["PoissonNonsym"]


@register_problem
class PoissonNonsym(Problem):
    name = "poisson_nonsym"
    description = ("Poisson, u = exp(x) sin(2y) + x^2 y on the unit square, Dirichlet left/bottom, "
                   "Neumann right/top")
    kind = "poisson"
    analyses = frozenset({"static"})

    def build_domain(self) -> QuadDomain:
        return QuadDomain.box(0.0, 1.0, 0.0, 1.0)

    def body_force(self, x: np.ndarray) -> np.ndarray:
        return (3.0 * np.exp(x[:, 0]) * np.sin(2.0 * x[:, 1]) - 2.0 * x[:, 1])[:, None]

    def boundary_conditions(self):
        return self.exact_mixed(("left", "bottom"), ("right", "top"))

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        return (np.exp(x[:, 0]) * np.sin(2.0 * x[:, 1]) + x[:, 0] ** 2 * x[:, 1])[:, None]

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        ex = np.exp(x[:, 0])
        gx = ex * np.sin(2.0 * x[:, 1]) + 2.0 * x[:, 0] * x[:, 1]
        gy = 2.0 * ex * np.cos(2.0 * x[:, 1]) + x[:, 0] ** 2
        return np.column_stack([gx, gy])[:, None, :]
