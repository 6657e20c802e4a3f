"""A plate in uniaxial tension with symmetry rollers: the exact solution every method must reproduce.

Plate [0, L] x [0, W] (plane stress or strain), roller u_x = 0 on x = 0, roller u_y = 0 on y = 0,
uniform traction sigma along x on x = L, top free. The exact field is the uniform uniaxial stress
sigma_xx = sigma, sigma_yy = sigma_xy = 0::

    u_x = sigma x / E',   u_y = -nu' sigma y / E',

with E' = E, nu' = nu in plane stress and E' = E / (1 - nu^2), nu' = nu / (1 - nu) in plane strain
(Timoshenko & Goodier 1970, sec. 8). FEM (any order) reproduces it to round-off; peridynamics
reaches it only as delta -> 0, through its surface effects (Madenci & Oterkus 2014, 4.3): the
free top edge and the loaded edge. The rollers are given by the exact field, so a method that
carries them on a layer outside the body (peridynamic image ghosts) sees its exact continuation.

Quantities are evaluated on the material boundary, x = L and y = W, by ``Solution.evaluate``: FEM and
RKPM interpolate there; particle methods, whose outer particles sit dx/2 inside the surface, take the
constant term of a local linear least-squares fit over the 9 nearest particles
(``ParticleSolution._extrapolate``), which is exact for a linear field, so the quantity's error is
that fit of the particles' own nodal errors (tests/test_pd.py checks it against the nearest
particle's error within 0.2 percentage points; the nearest particle's value itself would add the
offset dx / (2 L) to the relative error).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..geometry import QuadDomain
from ..problem import BoundaryCondition, Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["PlateTension"]


@register_problem
class PlateTension(Problem):
    name = "plate_tension"
    description = "plate in uniaxial tension with symmetry rollers: u_x = sigma x/E, u_y = -nu sigma y/E"
    kind = "elasticity"
    #: the parameters below, as typed attributes (set by Problem.__init__)
    L: float
    W: float
    sigma: float

    parameters: ClassVar[dict[str, Option]] = {
        "L": Option("float", 1.0, "plate length (x in [0, L])", low=0.0),
        "W": Option("float", 1.0, "plate width (y in [0, W])", low=0.0),
        "sigma": Option("float", 1.0e-3, "traction along x on x = L"),
    }
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 1.0 / 3.0, "plane": "stress"}
    #: a linear field: every consistent method is exact, no rate to expect
    expected_rates: ClassVar[dict] = {}

    def build_domain(self) -> QuadDomain:
        return QuadDomain.box(0.0, float(self.L), 0.0, float(self.W))

    def _constants(self) -> tuple[float, float]:
        E, nu = self.material.E, self.material.nu
        if self.material.plane == "strain":
            return E / (1.0 - nu**2), nu / (1.0 - nu)
        return E, nu

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        E, nu = self._constants()
        s = float(self.sigma)
        return np.column_stack([s * x[:, 0] / E, -nu * s * x[:, 1] / E])

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        E, nu = self._constants()
        s = float(self.sigma)
        g = np.zeros((len(x), 2, 2))
        g[:, 0, 0] = s / E
        g[:, 1, 1] = -nu * s / E
        return g

    def boundary_conditions(self) -> list[BoundaryCondition]:
        s = float(self.sigma)

        def traction(x, normal):
            return np.column_stack([np.full(len(x), s), np.zeros(len(x))])

        def free(x, normal):
            return np.zeros((len(x), 2))

        return [
            self.exact_dirichlet("left", components=(0,)),
            self.exact_dirichlet("bottom", components=(1,)),
            BoundaryCondition("right", "neumann", traction),
            BoundaryCondition("top", "neumann", free),
        ]

    def quantities(self) -> list[Quantity]:
        E, nu = self._constants()
        s, L, W = float(self.sigma), float(self.L), float(self.W)

        def end_displacement(sol) -> float:
            return float(sol.evaluate(np.array([[L, 0.5 * W]]))[0, 0])

        def contraction(sol) -> float:
            return float(sol.evaluate(np.array([[0.5 * L, W]]))[0, 1])

        return [
            Quantity("end_displacement", s * L / E, end_displacement,
                     "u_x at (L, W/2); particle methods: the value at that point of a linear least-squares fit "
                     "over the 9 nearest particles (exact for a linear field)", "sigma L / E'"),
            Quantity("lateral_contraction", -nu * s * W / E, contraction,
                     "u_y at (L/2, W); particle methods: the value at that point of a linear least-squares fit "
                     "over the 9 nearest particles (exact for a linear field)", "-nu' sigma W / E'"),
        ]
