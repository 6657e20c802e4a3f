"""A 1D elastic bar: static end load, and a wave from an end pulse (particle methods).

Bar x in [0, L], cross-section A, Young's modulus E, density rho (material E, rho; nu unused).

Static: x = 0 fixed, end force F on x = L:  u(x) = F x / (E A),  tip displacement F L / (E A).

Dynamic (``effects.dynamics``): at rest, x = L free; the end x = 0 is pushed with velocity v0
for t < t_pulse and held still afterwards, which sends a displacement step of height
v0 t_pulse into the bar at the wave speed c = sqrt(E / rho) (d'Alembert). The speed is
measured from the arrival times of half the step height at x = L/4 and x = 3L/4:
c = (L/2) / (t_3/4 - t_1/4), which cancels the (symmetric) smearing of the front; the run ends
at 0.95 L / c, before the reflection from the free end comes back to x = 3L/4.

The 2D domain [0, L] x [-L/20, L/20] only serves pictures and the spacing check: particles of a
1D model lie on its x axis (``dimension = 1``).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..geometry import QuadDomain
from ..problem import BoundaryCondition, Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["Bar1D", "arrival_time"]


def arrival_time(t: np.ndarray, u: np.ndarray, level: float) -> float:
    """First time the history u(t) reaches ``level`` (linear interpolation); nan if never."""
    t, u = np.asarray(t, float), np.asarray(u, float)
    above = np.nonzero(u >= level)[0]
    if len(above) == 0 or above[0] == 0:
        return float("nan")
    k = above[0]
    return float(t[k - 1] + (level - u[k - 1]) * (t[k] - t[k - 1]) / (u[k] - u[k - 1]))


@register_problem
class Bar1D(Problem):
    name = "bar_1d"
    description = "1D bar: static end load u = F x/(E A); end pulse travels at sqrt(E/rho)"
    kind = "elasticity"
    galerkin = False
    dimension = 1
    #: the parameters below, as typed attributes (set by Problem.__init__)
    L: float
    A: float
    F: float
    v0: float
    t_pulse: float

    parameters: ClassVar[dict[str, Option]] = {
        "L": Option("float", 1.0, "bar length (x in [0, L])", low=0.0),
        "A": Option("float", 1.0, "cross-section area", low=0.0),
        "F": Option("float", 1.0e-3, "static end force on x = L"),
        "v0": Option("float", 1.0e-3, "end velocity of the pulse (dynamics)"),
        "t_pulse": Option("float", 0.1, "pulse duration as a fraction of L / c (dynamics)", low=0.0),
    }
    default_material: ClassVar[dict] = {"E": 1.0, "nu": 0.25, "plane": "stress", "rho": 1.0}
    expected_rates: ClassVar[dict] = {}

    @property
    def n_components(self) -> int:
        return 1

    def cross_section_area(self) -> float:
        return float(self.A)

    def build_domain(self) -> QuadDomain:
        L = float(self.L)
        return QuadDomain.box(0.0, L, -L / 20, L / 20)

    @property
    def wave_speed(self) -> float:
        return float(np.sqrt(self.material.E / self.material.rho))

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        return (float(self.F) / (self.material.E * float(self.A)) * np.asarray(x)[:, 0])[:, None]

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        g = np.zeros((len(x), 1, 2))
        g[:, 0, 0] = float(self.F) / (self.material.E * float(self.A))
        return g

    def boundary_conditions(self) -> list[BoundaryCondition]:
        traction = float(self.F) / float(self.A)
        return [BoundaryCondition("left", "dirichlet", lambda x: np.zeros((len(x), 1))),
                BoundaryCondition("right", "neumann", lambda x, n: np.full((len(x), 1), traction))]

    def dynamic_conditions(self) -> list[BoundaryCondition]:
        v0, tp = float(self.v0), float(self.t_pulse) * float(self.L) / self.wave_speed
        return [BoundaryCondition("left", "velocity", lambda t: v0 if t < tp else 0.0)]

    def probes(self) -> dict[str, tuple[tuple[float, float], int]]:
        L = float(self.L)
        return {"u_quarter": ((0.25 * L, 0.0), 0), "u_three_quarter": ((0.75 * L, 0.0), 0)}

    def t_end(self) -> float:
        return 0.95 * float(self.L) / self.wave_speed

    def _measured_wave_speed(self, solution) -> float:
        h = solution.history
        step = float(self.v0) * float(self.t_pulse) * float(self.L) / self.wave_speed
        t1 = arrival_time(h["t"], h["u_quarter"], 0.5 * step)
        t3 = arrival_time(h["t"], h["u_three_quarter"], 0.5 * step)
        if not (np.isfinite(t1) and np.isfinite(t3)):
            from ..errors import NotMeasurableError

            raise NotMeasurableError(
                f"the wave front did not reach x = 3L/4 by t = {float(h['t'][-1]):.4g}: run it to at least "
                f"{0.75 * float(self.L) / self.wave_speed:.4g} (effects.dynamics.t_end)")
        return 0.5 * float(self.L) / (t3 - t1)

    def quantities(self) -> list[Quantity]:
        F, E, A, L = float(self.F), self.material.E, float(self.A), float(self.L)

        def tip(solution) -> float:
            # particles sit at cell centres: extrapolate the last two linearly to the end x = L
            x = solution.nodes[:, 0]
            a, b = np.argsort(x)[-2:]
            ua, ub = solution.values[a, 0], solution.values[b, 0]
            return float(ub + (ub - ua) * (L - x[b]) / (x[b] - x[a]))

        return [
            Quantity("tip_displacement", F * L / (E * A), tip,
                     "displacement at x = L (the last two particles extrapolated)", "u = F x / (E A)"),
            Quantity("wave_speed", self.wave_speed, self._measured_wave_speed,
                     "front speed between x = L/4 and 3L/4", "c = sqrt(E / rho)",
                     requires=("dynamics",)),
        ]
