"""Poisson on the unit square with u = sin(pi x) sin(pi y), u = 0 on the whole boundary.

-lap u = f = 2 pi^2 sin(pi x) sin(pi y). The solution is symmetric about x = 1/2 and y = 1/2, so
Q2 elements superconverge in H1 at the element level here (a documented fact; poisson_nonsym is
the problem for honest rates).
"""

from __future__ import annotations

import numpy as np

from ..geometry import QuadDomain
from ..problem import Problem, register_problem

__all__ = ["PoissonSine"]


@register_problem
class PoissonSine(Problem):
    name = "poisson_sine"
    description = "Poisson, u = sin(pi x) sin(pi y) on the unit square, homogeneous Dirichlet"
    kind = "poisson"
    analyses = frozenset({"static"})

    def build_domain(self) -> QuadDomain:
        return QuadDomain.box(0.0, 1.0, 0.0, 1.0)

    def body_force(self, x: np.ndarray) -> np.ndarray:
        return (2 * np.pi**2 * np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]))[:, None]

    def boundary_conditions(self):
        return [self.exact_dirichlet(p) for p in ("bottom", "right", "top", "left")]

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        return (np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]))[:, None]

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        sx, sy = np.sin(np.pi * x[:, 0]), np.sin(np.pi * x[:, 1])
        cx, cy = np.cos(np.pi * x[:, 0]), np.cos(np.pi * x[:, 1])
        return (np.pi * np.column_stack([cx * sy, sx * cy]))[:, None, :]
