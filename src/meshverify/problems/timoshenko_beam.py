"""Timoshenko cantilever beam under a parabolic end shear (Timoshenko & Goodier 1970, sec. 21).

Beam x in [0, L], y in [-D/2, D/2], unit thickness, I = D^3/12; the end x = L carries the total
shear force P (per unit thickness) as a parabolic traction, the end x = 0 is held at the exact
displacement. Plane stress (E, nu); for plane strain replace E -> E/(1 - nu^2), nu -> nu/(1 - nu)::

    u_x = -P y / (6 E I) [ (6 L - 3 x) x + (2 + nu)(y^2 - D^2/4) ]
    u_y =  P / (6 E I) [ 3 nu y^2 (L - x) + (4 + 5 nu) D^2 x / 4 + (3 L - x) x^2 ]

    sigma_xx = -P (L - x) y / I,   sigma_yy = 0,   sigma_xy = P / (2 I) (D^2/4 - y^2).

Signs (checked): div sigma = 0; the traction on x = L, sigma n with n = (1, 0), is
(0, P/(2I)(D^2/4 - y^2)), whose integral over the depth is +P, and the tip moves in the same
direction, u_y(L, 0) = P L (8 L^2 + (4 + 5 nu) D^2) / (24 E I) > 0 for P > 0; top and bottom are
traction free (sigma_xy = 0 at y = +-D/2). The defaults (L = 48, D = 12, P = 1000, E = 3e7,
nu = 0.3) give |u_y(L, 0)| = 0.0089 exactly (quoted as 0.00890, e.g. Belytschko, Lu & Gu 1994, EFG).
The clamped end is the exact displacement on the whole edge x = 0 (the reactions there are the
exact tractions: a resultant -P and a moment balancing P L).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..geometry import QuadDomain
from ..problem import Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["TimoshenkoBeam"]


@register_problem
class TimoshenkoBeam(Problem):
    name = "timoshenko_beam"
    description = "Cantilever with parabolic end shear (Timoshenko & Goodier), tip deflection 0.00890"
    kind = "elasticity"
    #: the parameters below, as typed attributes (set by Problem.__init__)
    L: float
    D: float
    P: float

    parameters: ClassVar[dict[str, Option]] = {
        "L": Option("float", 48.0, "beam length (x in [0, L])", low=0.0),
        "D": Option("float", 12.0, "beam depth (y in [-D/2, D/2])", low=0.0),
        "P": Option("float", 1000.0, "total end shear force per unit thickness on x = L"),
    }
    default_material: ClassVar[dict] = {"E": 3.0e7, "nu": 0.3, "plane": "stress"}

    def build_domain(self) -> QuadDomain:
        L, D = float(self.L), float(self.D)
        return QuadDomain.box(0.0, L, -D / 2, D / 2)

    # ---- exact solution --------------------------------------------------------------------
    @property
    def inertia(self) -> float:
        return float(self.D) ** 3 / 12.0

    def _elastic_constants(self) -> tuple[float, float]:
        """E, nu of the plane-stress formula (converted for plane strain)."""
        E, nu = self.material.E, self.material.nu
        if self.material.plane == "strain":
            return E / (1.0 - nu**2), nu / (1.0 - nu)
        return E, nu

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        L, D, P, I = float(self.L), float(self.D), float(self.P), self.inertia
        E, nu = self._elastic_constants()
        X, Y = x[:, 0], x[:, 1]
        c = P / (6.0 * E * I)
        ux = -c * Y * ((6 * L - 3 * X) * X + (2 + nu) * (Y**2 - D**2 / 4))
        uy = c * (3 * nu * Y**2 * (L - X) + (4 + 5 * nu) * D**2 * X / 4 + (3 * L - X) * X**2)
        return np.column_stack([ux, uy])

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        L, D, P, I = float(self.L), float(self.D), float(self.P), self.inertia
        E, nu = self._elastic_constants()
        X, Y = x[:, 0], x[:, 1]
        c = P / (6.0 * E * I)
        g = np.empty((len(x), 2, 2))
        g[:, 0, 0] = -c * Y * (6 * L - 6 * X)
        g[:, 0, 1] = -c * ((6 * L - 3 * X) * X + (2 + nu) * (3 * Y**2 - D**2 / 4))
        g[:, 1, 0] = c * (-3 * nu * Y**2 + (4 + 5 * nu) * D**2 / 4 + 6 * L * X - 3 * X**2)
        g[:, 1, 1] = c * 6 * nu * Y * (L - X)
        return g

    def boundary_conditions(self):
        return [
            self.exact_dirichlet("left"),
            self.exact_neumann("right"),
            self.exact_neumann("top"),
            self.exact_neumann("bottom"),
        ]

    # ---- quantities ------------------------------------------------------------------------
    def tip_deflection_exact(self) -> float:
        """u_y(L, 0), signed: magnitude P L (8 L^2 + (4 + 5 nu) D^2) / (24 E I) (plane-strain constants if
        so), in the direction of the load; a beam that bends the wrong way is 200 % off, not 0 %."""
        return float(self.exact_u(np.array([[float(self.L), 0.0]]))[0, 1])

    def quantities(self) -> list[Quantity]:
        tip = np.array([[float(self.L), 0.0]])
        return [
            Quantity(
                "tip_deflection",
                self.tip_deflection_exact(),
                lambda sol: float(sol.evaluate(tip)[0, 1]),
                "u_y at the tip (L, 0), signed",
                "exact (Timoshenko & Goodier 1970) for the given parameters; 0.00890 for the "
                "defaults L=48, D=12, P=1000, E=3e7, nu=0.3, plane stress",
            )
        ]
