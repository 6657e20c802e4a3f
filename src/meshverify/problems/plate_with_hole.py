"""Kirsch: infinite plate with a circular hole of radius a under remote tension sigma0 along x.

Modelled on the quarter plate [0, width]^2 minus the disc r < a (symmetry rollers on x = 0 and
y = 0, the exact Kirsch tractions on the outer edges x = width and y = width, hole traction free).
Kirsch 1898, "Die Theorie der Elastizitaet und die Beduerfnisse der Festigkeitslehre", VDI 42; the
finite quarter plate with exact tractions is the benchmark of Szabo & Babuska 1991 and of many
meshfree papers (e.g. Belytschko, Lu & Gu 1994). Displacements: Barber 2010, "Elasticity", ch. 8.

Polar stresses (r, th = polar coordinates of x)::

    sigma_rr = s/2 (1 - a^2/r^2) + s/2 (1 - 4 a^2/r^2 + 3 a^4/r^4) cos 2th
    sigma_tt = s/2 (1 + a^2/r^2) - s/2 (1 + 3 a^4/r^4) cos 2th
    sigma_rt = -s/2 (1 + 2 a^2/r^2 - 3 a^4/r^4) sin 2th

Cartesian::

    sigma_xx = s [1 - a^2/r^2 (3/2 cos 2th + cos 4th) + 3/2 a^4/r^4 cos 4th]
    sigma_yy = s [-a^2/r^2 (1/2 cos 2th - cos 4th) - 3/2 a^4/r^4 cos 4th]
    sigma_xy = s [-a^2/r^2 (1/2 sin 2th + sin 4th) + 3/2 a^4/r^4 sin 4th]

Displacements with the shear modulus mu and the Kolosov constant kappa (3 - 4 nu plane strain,
(3 - nu)/(1 + nu) plane stress)::

    u_r  = s/(4 mu) [ r ((kappa - 1)/2 + cos 2th) + a^2/r (1 + (1 + kappa) cos 2th) - a^4/r^3 cos 2th ]
    u_th = s/(4 mu) [ (1 - kappa) a^2/r - r - a^4/r^3 ] sin 2th

u_x = u_r cos th - u_th sin th, u_y = u_r sin th + u_th cos th; the gradient follows by the chain
rule d/dx = cos th d/dr - sin th / r d/dth, d/dy = sin th d/dr + cos th / r d/dth. The field has
u_x = 0 on x = 0 and u_y = 0 on y = 0 (no rigid motion to remove). Peak hoop stress
sigma_xx(0, a) = 3 sigma0; sigma_yy(a, 0) = -sigma0.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..errors import SceneError
from ..geometry import QuarterPlateWithHole
from ..problem import BoundaryCondition, Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["PlateWithHole", "kirsch_stress"]


def kirsch_stress(x: np.ndarray, a: float, sigma0: float) -> np.ndarray:
    """Kirsch's Cartesian stress (n, 2, 2) at points x (n, 2) (independent of the material)."""
    r = np.hypot(x[:, 0], x[:, 1])
    th = np.arctan2(x[:, 1], x[:, 0])
    q2, q4 = (a / r) ** 2, (a / r) ** 4
    c2, c4, s2, s4 = np.cos(2 * th), np.cos(4 * th), np.sin(2 * th), np.sin(4 * th)
    sxx = sigma0 * (1 - q2 * (1.5 * c2 + c4) + 1.5 * q4 * c4)
    syy = sigma0 * (-q2 * (0.5 * c2 - c4) - 1.5 * q4 * c4)
    sxy = sigma0 * (-q2 * (0.5 * s2 + s4) + 1.5 * q4 * s4)
    return np.stack([np.stack([sxx, sxy], -1), np.stack([sxy, syy], -1)], axis=1)


@register_problem
class PlateWithHole(Problem):
    name = "plate_with_hole"
    description = "Kirsch plate with a circular hole under uniaxial tension; hoop stress 3 sigma0 at (0, a)"
    kind = "elasticity"
    #: the parameters below, as typed attributes (set by Problem.__init__)
    a: float
    width: float
    sigma0: float

    parameters: ClassVar[dict[str, Option]] = {
        "a": Option("float", 1.0, "hole radius", low=0.0),
        "width": Option("float", 5.0, "side of the quarter plate [0, width]^2 (must exceed a)", low=0.0),
        "sigma0": Option("float", 1.0, "remote tension along x"),
    }
    default_material: ClassVar[dict] = {"E": 1.0e3, "nu": 0.3, "plane": "stress"}

    def build_domain(self) -> QuarterPlateWithHole:
        a, w = float(self.a), float(self.width)
        if not 0.0 < a < w:
            raise SceneError("problem.width", w, f"a number greater than the hole radius a = {a:g}",
                             "leaves no plate around the hole")
        return QuarterPlateWithHole(a, w)

    # ---- exact solution --------------------------------------------------------------------
    def _polar(self, x: np.ndarray):
        a, s = float(self.a), float(self.sigma0)
        k, mu = self.material.kappa, self.material.mu
        r = np.hypot(x[:, 0], x[:, 1])
        th = np.arctan2(x[:, 1], x[:, 0])
        c2, s2 = np.cos(2 * th), np.sin(2 * th)
        C = s / (4.0 * mu)
        a2, a4 = a**2, a**4
        ur = C * (r * ((k - 1) / 2 + c2) + a2 / r * (1 + (1 + k) * c2) - a4 / r**3 * c2)
        ut_amp = C * ((1 - k) * a2 / r - r - a4 / r**3)
        ut = ut_amp * s2
        ur_r = C * ((k - 1) / 2 + c2 - a2 / r**2 * (1 + (1 + k) * c2) + 3 * a4 / r**4 * c2)
        ur_t = C * (-2 * r * s2 - 2 * a2 / r * (1 + k) * s2 + 2 * a4 / r**3 * s2)
        ut_r = C * (-(1 - k) * a2 / r**2 - 1 + 3 * a4 / r**4) * s2
        ut_t = 2 * ut_amp * c2
        return r, th, ur, ut, ur_r, ur_t, ut_r, ut_t

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        _, th, ur, ut, *_ = self._polar(x)
        c, s = np.cos(th), np.sin(th)
        return np.column_stack([ur * c - ut * s, ur * s + ut * c])

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        r, th, ur, ut, ur_r, ur_t, ut_r, ut_t = self._polar(x)
        c, s = np.cos(th), np.sin(th)
        dux_dr = ur_r * c - ut_r * s
        dux_dt = ur_t * c - ur * s - ut_t * s - ut * c
        duy_dr = ur_r * s + ut_r * c
        duy_dt = ur_t * s + ur * c + ut_t * c - ut * s
        g = np.empty((len(x), 2, 2))
        g[:, 0, 0] = c * dux_dr - s / r * dux_dt
        g[:, 0, 1] = s * dux_dr + c / r * dux_dt
        g[:, 1, 0] = c * duy_dr - s / r * duy_dt
        g[:, 1, 1] = s * duy_dr + c / r * duy_dt
        return g

    def boundary_conditions(self):
        def zero_traction(x, normal):
            return np.zeros((len(x), 2))

        return [
            self.exact_dirichlet("bottom", components=(1,)),  # roller: u_y = 0 on y = 0
            self.exact_dirichlet("left", components=(0,)),  # roller: u_x = 0 on x = 0
            self.exact_neumann("right"),
            self.exact_neumann("top"),
            BoundaryCondition("hole", "neumann", zero_traction),
        ]

    # ---- quantities ------------------------------------------------------------------------
    def quantities(self) -> list[Quantity]:
        point = np.array([[0.0, float(self.a)]])

        def hoop(sol) -> float:
            return float(self.material.stress(sol.gradient(point))[0, 0, 0])

        return [
            Quantity(
                "hoop_stress_max",
                3.0 * float(self.sigma0),
                hoop,
                "sigma_xx at (0, a), the top of the hole",
                "exact: Kirsch 1898, stress concentration factor 3 (the exact tractions on the outer "
                "edges make it exact for the finite quarter plate too)",
            )
        ]
