"""A plate with a centre crack 2a under remote tension: Griffith's critical stress.

Plate [-W/2, W/2] x [-H/2, H/2], crack on y = 0 for |x| <= a (a pre-crack: no bond crosses it),
uniform traction sigma on the top and bottom edges, the sides free. Plane stress, brittle, fracture
energy G0 (the scene's ``effects.fracture.G0``). Griffith (1921), infinite plate, plane stress::

    sigma_c = sqrt(E G0 / (pi a)).

Finite width: K_I = sigma sqrt(pi a) F(a/W) with Feddersen's secant factor and Tada's polynomial
(Tada, Paris & Irwin 2000, p. 5.2; accurate to 0.1 % for 2a/W <= 0.7),
F = (1 - 0.025 (2a/W)^2 + 0.06 (2a/W)^4) sqrt(sec(pi a / W)), so the reference is
sigma_c = sqrt(E G0 / (pi a)) / F. The default plate is twice as tall as wide (H = 2W), so the
finite height changes K by much less than the width does (Isida 1971: under 1 % for H/W >= 2 at
2a/W = 0.4).

Quantities (fracture runs): ``first_break_stress`` (the load at which the first bond breaks, from
the break history of a static run) and ``failure_stress`` (the largest load of the saw-tooth),
both against sigma_c; ``crack_asymmetry`` (|right tip - left tip| extent, in particle spacings,
reference 0). The run stops when the broken zone has grown by ``growth`` a on each side.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..errors import SceneError
from ..geometry import QuadDomain
from ..problem import BoundaryCondition, Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["PlateCenterCrack", "width_factor"]


def width_factor(a: float, W: float) -> float:
    """F(a/W) of the module docstring (centre crack 2a in a strip of width W)."""
    r = 2.0 * a / W
    return (1.0 - 0.025 * r**2 + 0.06 * r**4) * math.sqrt(1.0 / math.cos(math.pi * a / W))


@register_problem
class PlateCenterCrack(Problem):
    name = "plate_center_crack"
    description = "plate with a centre crack 2a under remote tension: Griffith sigma_c = sqrt(E G0/(pi a))/F"
    kind = "elasticity"
    has_exact = False
    #: a fracture problem of the particle methods (no Galerkin scenes)
    galerkin = False
    expected_rates: ClassVar[dict] = {}
    #: the parameters below, as typed attributes (set by Problem.__init__)
    W: float
    H: float
    a: float
    sigma: float
    G0: float
    growth: float

    parameters: ClassVar[dict[str, Option]] = {
        "W": Option("float", 1.0, "plate width (x in [-W/2, W/2])", low=0.0),
        "H": Option("float", 2.0, "plate height (y in [-H/2, H/2])", low=0.0),
        "a": Option("float", 0.2, "half crack length", low=0.0),
        "sigma": Option("float", 1.0e-3, "remote traction on top and bottom (scaled by the break history)"),
        "G0": Option("float", 1.0e-5, "fracture energy of the reference sigma_c (use the same as effects.fracture.G0)",
                     low=0.0),
        "growth": Option("float", 0.5, "stop when each crack tip has grown by this fraction of a", low=0.0),
    }
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 1.0 / 3.0, "plane": "stress"}

    def build_domain(self) -> QuadDomain:
        W, H, a = float(self.W), float(self.H), float(self.a)
        if not 0.0 < 2 * a < W:
            raise SceneError("problem.a", a, f"(0, {W / 2:g}): the crack must lie inside the plate", "is out of range")
        return QuadDomain.box(-W / 2, W / 2, -H / 2, H / 2)

    @property
    def sigma_c(self) -> float:
        E, G0, a = self.material.E, float(self.G0), float(self.a)
        return math.sqrt(E * G0 / (math.pi * a)) / width_factor(a, float(self.W))

    def check_effects(self, effects: dict) -> None:
        """The Griffith reference sigma_c uses problem.G0: a fracture effect must break bonds with the
        same energy (G0 given and equal), or the comparison measures two different materials."""
        fracture = effects.get("fracture")
        if fracture is None:
            return
        if fracture.get("G0") is None:
            raise SceneError("effects.fracture.s0", fracture.get("s0"),
                             f"effects.fracture.G0 = {self.G0:g} (problem.G0)",
                             "cannot be compared with the Griffith stress, which needs the fracture energy G0")
        if not math.isclose(float(fracture["G0"]), float(self.G0), rel_tol=1e-12):
            raise SceneError("effects.fracture.G0", fracture["G0"], f"{self.G0:g} (problem.G0, from which the "
                             "reference sigma_c is computed), or set problem.G0 to the same value",
                             "disagrees with the problem's fracture energy")

    def precracks(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        a = float(self.a)
        return [((-a, 0.0), (a, 0.0))]

    def boundary_conditions(self) -> list[BoundaryCondition]:
        s = float(self.sigma)

        def pull(x, normal):
            return np.column_stack([np.zeros(len(x)), s * normal[:, 1]])

        def free(x, normal):
            return np.zeros((len(x), 2))

        return [BoundaryCondition("top", "neumann", pull), BoundaryCondition("bottom", "neumann", pull),
                BoundaryCondition("left", "neumann", free), BoundaryCondition("right", "neumann", free)]

    def fracture_stop(self, history) -> bool:
        """True once both tips have grown by ``growth`` a (the history of a static fracture run)."""
        a, grow = float(self.a), float(self.growth)
        return bool(history.x_max and history.x_max[-1] >= a * (1 + grow) and history.x_min[-1] <= -a * (1 + grow))

    def quantities(self) -> list[Quantity]:
        s, sc = float(self.sigma), self.sigma_c

        def first(sol) -> float:
            return s * float(np.asarray(sol.history["load_factor"])[0])

        def peak(sol) -> float:
            return s * float(np.max(sol.history["load_factor"]))

        def asymmetry(sol) -> float:
            h = sol.history
            x = sol.nodes
            dx = float(np.min(np.abs(np.diff(np.unique(x[:, 0])))))
            return abs(float(h["x_max"][-1]) + float(h["x_min"][-1])) / dx

        src = "Griffith 1921 with the finite-width factor of Tada, Paris & Irwin"
        return [
            Quantity("first_break_stress", sc, first, "remote stress at the first broken bond", src,
                     requires=("fracture",)),
            Quantity("failure_stress", sc, peak, "largest remote stress of the break sequence", src,
                     requires=("fracture",)),
            Quantity("crack_asymmetry", 0.0, asymmetry, "|x_right + x_left| of the broken zone in spacings",
                     "symmetry of the problem", requires=("fracture",)),
        ]
