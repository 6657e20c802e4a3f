"""A 3D block in uniaxial tension (particle methods in 3D): the exact uniform stress field.

Block [0, L] x [0, W] x [0, W], isotropic (E, nu), uniform traction sigma along x on x = L, the
lateral faces y = 0, W and z = 0, W free. The exact field is the uniaxial stress
sigma_xx = sigma, all other components zero (Timoshenko & Goodier 1970, sec. 1-5)::

    u_x = sigma x / E,   u_y = -nu sigma (y - W/2) / E,   u_z = -nu sigma (z - W/2) / E,

centred on the block's axis, so that the only rigid modes removed are those of the face x = 0.
Boundary conditions: x = 0 ("left") carries the exact field on all three components (u_x = 0, and
the lateral contraction of the exact field, which holds the rigid modes without straining the
body); x = L ("right") carries the traction, which peridynamics applies as a body force in a load
layer outside the block (as for ``plate_tension``).

The framework's domain is 2D (pictures, the scene's spacing check): the x-y face [0, L] x [0, W];
the z extent (0, W) is ``z_extent``, which ``meshverify.particles`` uses to extrude the lattice.
``exact_u`` takes points (n, 3) or (n, 2) (the latter on the mid-plane z = W/2) and returns (n, 3);
``exact_grad`` returns (n, 3, 3).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..geometry import QuadDomain
from ..problem import BoundaryCondition, Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["Block3DTension"]


@register_problem
class Block3DTension(Problem):
    name = "block_3d_tension"
    description = "3D block in uniaxial tension, lateral faces free: u = sigma (x, -nu (y - W/2), -nu (z - W/2))/E"
    kind = "elasticity"
    galerkin = False
    dimension = 3
    #: the parameters below, as typed attributes (set by Problem.__init__)
    L: float
    W: float
    sigma: float

    parameters: ClassVar[dict[str, Option]] = {
        "L": Option("float", 1.0, "block length (x in [0, L])", low=0.0),
        "W": Option("float", 0.5, "block width and height (y, z in [0, W])", low=0.0),
        "sigma": Option("float", 1.0e-3, "traction along x on x = L"),
    }
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 0.25}
    #: a linear field: every consistent method is exact, no rate to expect
    expected_rates: ClassVar[dict] = {}

    @property
    def n_components(self) -> int:
        return 3

    @property
    def z_extent(self) -> tuple[float, float]:
        return 0.0, float(self.W)

    def build_domain(self) -> QuadDomain:
        return QuadDomain.box(0.0, float(self.L), 0.0, float(self.W))

    def _points3(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        if x.shape[1] == 3:
            return x
        return np.column_stack([x[:, 0], x[:, 1], np.full(len(x), 0.5 * float(self.W))])

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        x = self._points3(x)
        E, nu, s, c = self.material.E, self.material.nu, float(self.sigma), 0.5 * float(self.W)
        return np.column_stack([s * x[:, 0] / E, -nu * s * (x[:, 1] - c) / E, -nu * s * (x[:, 2] - c) / E])

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        E, nu, s = self.material.E, self.material.nu, float(self.sigma)
        g = np.zeros((len(x), 3, 3))
        g[:, 0, 0] = s / E
        g[:, 1, 1] = g[:, 2, 2] = -nu * s / E
        return g

    def exact_stress(self, x: np.ndarray) -> np.ndarray:
        """sigma_xx = sigma, the rest zero, (n, 3, 3)."""
        out = np.zeros((len(x), 3, 3))
        out[:, 0, 0] = float(self.sigma)
        return out

    def boundary_conditions(self) -> list[BoundaryCondition]:
        s = float(self.sigma)

        def traction(x, normal):
            return np.column_stack([np.full(len(x), s), np.zeros(len(x)), np.zeros(len(x))])

        return [self.exact_dirichlet("left"), BoundaryCondition("right", "neumann", traction)]

    def quantities(self) -> list[Quantity]:
        E, nu = self.material.E, self.material.nu
        s, L, W = float(self.sigma), float(self.L), float(self.W)

        def end_displacement(sol) -> float:
            return float(sol.evaluate(np.array([[L, 0.5 * W, 0.5 * W]]))[0, 0])

        def contraction(sol) -> float:
            return float(sol.evaluate(np.array([[0.5 * L, W, 0.5 * W]]))[0, 1])

        return [
            Quantity("end_displacement", s * L / E, end_displacement, "u_x at (L, W/2, W/2)", "sigma L / E"),
            Quantity("lateral_contraction", -0.5 * nu * s * W / E, contraction, "u_y at (L/2, W, W/2)",
                     "-nu sigma W / (2 E)"),
        ]
