"""Patch tests for elasticity on the unit square: a linear and a quadratic displacement field.

Both fields are polynomials, u_i = sum_k c_ik p_k(x, y) with p = (1, x, y, x^2, x y, y^2):

``patch_linear`` (zero body force; every coefficient nonzero and different, so no strain
component vanishes and no two coincide)::

    u_x = 0.11 + 0.23 x + 0.37 y,
    u_y = 0.05 + 0.19 x + 0.29 y.

``patch_quadratic`` (the linear part plus)::

    u_x += 0.13 x^2 + 0.07 x y + 0.17 y^2,
    u_y += 0.09 x^2 + 0.15 x y + 0.21 y^2,

with the consistent constant body force b = -div sigma, sigma = lam tr(eps) I + 2 mu eps,
lam and mu of the material (the effective 2D lam in plane stress)::

    b_x = -[(lam + mu)(2 A_x + B_y) + mu (2 A_x + 2 C_x)],
    b_y = -[(lam + mu)(B_x + 2 C_y) + mu (2 A_y + 2 C_y)],

where u_i has the quadratic coefficients A_i x^2 + B_i x y + C_i y^2.

Boundary data: exact displacement on ``left`` and ``bottom``, exact traction sigma n on ``right``
and ``top``. A method that reproduces polynomials of the field's degree and integrates the weak form
consistently recovers the field to round-off (Irons & Razzaque 1972 for the patch test; Dolbow &
Belytschko 1999 and Chen et al. 2001 for meshfree integration), so convergence rates mean nothing
here: ``expected_rates = {}``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..geometry import QuadDomain
from ..problem import Problem, register_problem

__all__ = ["PatchLinear", "PatchQuadratic"]

#: coefficients of (1, x, y) per component
LINEAR = np.array([[0.11, 0.23, 0.37], [0.05, 0.19, 0.29]])
#: coefficients of (x^2, x y, y^2) per component
QUADRATIC = np.array([[0.13, 0.07, 0.17], [0.09, 0.15, 0.21]])


class _Patch(Problem):
    """Polynomial displacement field of degree <= 2 on the unit square (not registered)."""

    kind = "elasticity"
    analyses = frozenset({"static"})
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 0.3, "plane": "stress"}
    expected_rates: ClassVar[dict] = {}
    #: (2, 3) coefficients of (x^2, x y, y^2)
    quadratic: ClassVar[np.ndarray] = np.zeros((2, 3))

    def build_domain(self) -> QuadDomain:
        return QuadDomain.box(0.0, 1.0, 0.0, 1.0)

    def boundary_conditions(self):
        return self.exact_mixed(("left", "bottom"), ("right", "top"))

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        X, Y = x[:, 0], x[:, 1]
        basis = np.column_stack([np.ones_like(X), X, Y, X * X, X * Y, Y * Y])  # (n, 6)
        coef = np.hstack([LINEAR, self.quadratic])  # (2, 6)
        return basis @ coef.T

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        X, Y = x[:, 0:1], x[:, 1:2]
        A, B, C = self.quadratic[:, 0], self.quadratic[:, 1], self.quadratic[:, 2]
        dx = LINEAR[:, 1][None, :] + 2.0 * A[None, :] * X + B[None, :] * Y  # (n, 2)
        dy = LINEAR[:, 2][None, :] + B[None, :] * X + 2.0 * C[None, :] * Y
        return np.stack([dx, dy], axis=2)

    def body_force(self, x: np.ndarray) -> np.ndarray:
        lam, mu = self.material.lam, self.material.mu
        (Ax, Bx, Cx), (Ay, By, Cy) = self.quadratic
        bx = -((lam + mu) * (2 * Ax + By) + mu * (2 * Ax + 2 * Cx))
        by = -((lam + mu) * (Bx + 2 * Cy) + mu * (2 * Ay + 2 * Cy))
        return np.tile([bx, by], (len(x), 1)).astype(float)


@register_problem
class PatchLinear(_Patch):
    name = "patch_linear"
    description = "Elasticity patch test: linear displacement on the unit square, no body force"


@register_problem
class PatchQuadratic(_Patch):
    name = "patch_quadratic"
    description = "Elasticity patch test: quadratic displacement on the unit square with its body force"
    quadratic = QUADRATIC
