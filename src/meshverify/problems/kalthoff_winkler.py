"""Kalthoff-Winkler edge-cracked plate under impact: a mode-II loaded notch kinks at about 70 degrees.

Plate x in [0, L], y in [-H/2, H/2] (L = 0.1 m along the impact, H = 0.2 m; Kalthoff & Winkler
1988, Kalthoff 2000), two notches along +x from the impacted edge x = 0, on y = +-b (b = 0.025 m)
for 0 <= x <= a (a = 0.05 m): pre-cracks, no bond crosses them (each is extended to x = -a
through the velocity layer, so that the layer pushes only the part between the notches). The
projectile is a layer of particles of thickness delta outside the edge x = 0 for |y| < b (the
boundary part ``impact``) moving with the prescribed velocity u_x' = v0 (u_y of the layer is free
material), the rest of the boundary is free. Maraging steel 18Ni(300): E = 191 GPa, rho = 8000
kg/m^3, nu = 1/4 in plane strain (the value bond-based PD fixes there), G0 = 22170 J/m^2 (the
scene's ``effects.fracture.G0``), v0 = 32 m/s, t_end = 90 us (Silling 2002, "Dynamic fracture
modeling with a meshfree peridynamic code"; Ha & Bobaru 2011; Madenci & Oterkus 2014, 6.4).

The experiment (brittle regime, v0 up to about 30 m/s): from each notch tip a crack runs at about
70 degrees to the notch direction, away from the impacted strip (the upper crack towards +x, +y).
The maximum hoop-stress criterion of pure mode II gives 70.5 degrees (Erdogan & Sih 1963).

Quantity ``crack_angle`` (runs with dynamics and fracture): for each notch, the particles with
damage > ``damage_threshold`` that are connected (8-neighbour lattice graph) to the tip region
(within 2 delta of the tip) and lie farther than ``fit_start`` horizons from the tip, on the side of
the notch away from the symmetry line; the direction of their total-least-squares line (the
principal axis of their positions, Pearson 1901) gives the angle to +x, folded so that the crack
heads away from the impacted strip. The quantity is the mean of the two notches (reference 70
degrees, Kalthoff 2000); ``crack_angle_asymmetry`` is their difference (reference 0).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..errors import SceneError
from ..geometry import PolygonDomain
from ..schema import Option
from .base import BoundaryCondition, Problem, Quantity, register_problem

__all__ = ["KalthoffWinkler", "crack_path_angle"]

#: the angle of the experiment (Kalthoff 2000, brittle failure mode at low impact speeds)
EXPERIMENT_ANGLE = 70.0


def crack_path_angle(x: np.ndarray, damage: np.ndarray, tip: tuple[float, float], side: float, delta: float,
                     threshold: float = 0.35, fit_start: float = 3.0) -> tuple[float, int]:
    """Angle (degrees, to +x) of the crack grown from ``tip`` and the number of particles fitted.

    x (n, 2) particle reference positions on a lattice, damage (n,) in [0, 1], ``side`` +1 for a
    crack that grows towards +y (the upper notch), -1 towards -y. The damaged particles
    (damage > threshold) connected to the disc of radius 2 delta around the tip (through lattice
    neighbours, distance <= 1.5 dx) and farther than ``fit_start * delta`` from it, with
    side * (y - y_tip) > 0, are fitted by the principal axis d of their covariance matrix
    (total least squares); the angle is atan2(side * d_y, d_x) with d oriented away from the tip,
    so the upper and lower cracks of a symmetric run give the same angle. nan (and 0) when fewer
    than 5 particles qualify.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    x = np.asarray(x, float)
    damage = np.asarray(damage, float)
    dx = float(np.min(np.diff(np.unique(np.round(x[:, 0], 12)))))
    hot = np.nonzero(damage > threshold)[0]
    if len(hot) < 5:
        return float("nan"), 0
    p = x[hot]
    pairs = cKDTree(p).query_pairs(1.5 * dx, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p), len(p)))
    _, label = connected_components(graph, directed=False)
    r = np.hypot(p[:, 0] - tip[0], p[:, 1] - tip[1])
    seeds = np.unique(label[r <= 2.0 * delta])
    use = np.isin(label, seeds) & (r > fit_start * delta) & (side * (p[:, 1] - tip[1]) > 0)
    if use.sum() < 5:
        return float("nan"), int(use.sum())
    q = p[use]
    c = q - q.mean(axis=0)
    _, vecs = np.linalg.eigh(c.T @ c)
    d = vecs[:, -1]
    if np.dot(q.mean(axis=0) - np.asarray(tip), d) < 0:
        d = -d
    return float(np.degrees(math.atan2(side * d[1], d[0]))), int(use.sum())


@register_problem
class KalthoffWinkler(Problem):
    name = "kalthoff_winkler"
    description = "Kalthoff-Winkler edge-notched plate under impact: crack angle about 70 degrees (experiment)"
    kind = "elasticity"
    has_exact = False
    #: an impact problem of the particle methods (no Galerkin scenes, no static solve)
    galerkin = False
    analyses = frozenset({"explicit"})  # an impact: explicit runs only
    expected_rates: ClassVar[dict] = {}
    #: the parameters below, as typed attributes (set by Problem.__init__)
    L: float
    H: float
    a: float
    b: float
    v0: float
    ramp: float
    duration: float
    damage_threshold: float
    fit_start: float

    parameters: ClassVar[dict[str, Option]] = {
        "L": Option("float", 0.1, "plate length along the impact (x in [0, L]), m", low=0.0),
        "H": Option("float", 0.2, "plate height (y in [-H/2, H/2]), m", low=0.0),
        "a": Option("float", 0.05, "notch length from the impacted edge, m", low=0.0),
        "b": Option("float", 0.025, "notches on y = +-b; the projectile hits |y| < b, m", low=0.0),
        "v0": Option("float", 32.0, "projectile (velocity layer) speed along +x, m/s", low=0.0),
        "ramp": Option("float", 0.0, "rise time of the layer's velocity from 0 to v0 (0: sudden), s", low=0.0,
                       low_inclusive=True),
        "duration": Option("float", 9.0e-5, "default end time, s", low=0.0),
        "damage_threshold": Option("float", 0.35, "damage above which a particle belongs to the crack path",
                                   low=0.0, high=1.0),
        "fit_start": Option("float", 3.0, "crack particles closer to the tip than this many horizons are not fitted",
                            low=0.0, low_inclusive=True),
    }
    default_material: ClassVar[dict] = {"E": 191.0e9, "nu": 0.25, "plane": "strain", "rho": 8000.0}

    def build_domain(self) -> PolygonDomain:
        L, H, a, b = float(self.L), float(self.H), float(self.a), float(self.b)
        if not 0.0 < b < H / 2:
            raise SceneError("problem.b", b, f"(0, {H / 2:g}) (the notches lie inside the plate)", "is out of range")
        if not 0.0 < a < L:
            raise SceneError("problem.a", a, f"(0, {L:g}) (the notch tips lie inside the plate)", "is out of range")
        verts = [(0.0, -H / 2), (L, -H / 2), (L, H / 2), (0.0, H / 2), (0.0, b), (0.0, -b)]
        return PolygonDomain(verts, ["bottom", "right", "top", "left_upper", "impact", "left_lower"])

    def tips(self) -> list[tuple[float, float]]:
        """Notch tips (upper, lower)."""
        a, b = float(self.a), float(self.b)
        return [(a, b), (a, -b)]

    def precracks(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """The two notches, each extended to x = -a, through the velocity layer (only the impact
        layer lies at x < 0, so the extension cuts exactly the layer's bonds past the notches)."""
        a, b = float(self.a), float(self.b)
        return [((-a, b), (a, b)), ((-a, -b), (a, -b))]

    def _velocity(self, t: float) -> float:
        v0, ramp = float(self.v0), float(self.ramp)
        return v0 if ramp <= 0.0 else v0 * min(1.0, t / ramp)

    def boundary_conditions(self) -> list[BoundaryCondition]:
        return []  # an impact problem: no static solve (``dynamic_only``)

    def dynamic_conditions(self) -> list[BoundaryCondition]:
        return [BoundaryCondition("impact", "velocity", self._velocity, components=(0,))]

    def t_end(self) -> float:
        return float(self.duration)

    def crack_angles(self, sol) -> tuple[float, float]:
        """Angles of the upper and lower cracks (``crack_path_angle``) of a fracture run."""
        x, damage = sol.nodes, sol.fields["damage"]
        delta = getattr(sol, "horizon", None) or 3.0 * float(np.min(np.diff(np.unique(np.round(x[:, 0], 12)))))
        upper, lower = self.tips()
        kw = {"delta": delta, "threshold": float(self.damage_threshold), "fit_start": float(self.fit_start)}
        return crack_path_angle(x, damage, upper, 1.0, **kw)[0], crack_path_angle(x, damage, lower, -1.0, **kw)[0]

    def quantities(self) -> list[Quantity]:
        def angle(sol) -> float:
            return float(np.mean(self.crack_angles(sol)))

        def asymmetry(sol) -> float:
            up, low = self.crack_angles(sol)
            return abs(up - low)

        both = ("dynamics", "fracture")
        return [
            Quantity("crack_angle", EXPERIMENT_ANGLE, angle, "mean angle of the two cracks to the notch direction, "
                     "degrees (line fitted to the damaged particles grown from each tip)",
                     "Kalthoff 2000 (experiment); 70.5 deg max hoop stress in mode II", requires=both),
            Quantity("crack_angle_asymmetry", 0.0, asymmetry, "|upper - lower| crack angle, degrees",
                     "symmetry of the problem", requires=both),
        ]
