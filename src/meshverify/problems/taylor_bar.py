"""Taylor bar impact (Taylor 1948; the benchmark of Kamoulakos 1990, shipped by SPHinXsys and LS-DYNA).

A copper cylinder of length L0 = 32.4 mm and radius R0 = 3.2 mm hits a rigid frictionless wall at
v0 = 227 m/s. Axisymmetric (r, z) (or, with ``axisymmetric = false``, the plane-strain half plate
x in [0, R0], symmetric about x = 0): the bar occupies (R, Z) in [0, R0] x [0, L0] at t = 0, the wall
is the plane z = 0 (effects.contact point [0, 0], normal [0, 1]), the initial velocity is -v0 e_z
everywhere. Copper: E = 117 GPa, nu = 0.35, rho = 8930 kg/m^3; J2 plasticity with yield 0.4 GPa and
linear hardening 0.1 GPa (effects.plasticity); end time 80 us, when the bar is nearly at rest.

Axis: u_r = 0 on R = 0 is the symmetry condition; each method imposes it its own way (the FEM
reference fixes the radial velocity of the axis nodes), so the problem declares no boundary part.

Quantities (lengths in m):

- final_length L_f = max z of the bar, mushroom_radius R_f = max r (the outer corner of the face);
- eps_p_block (primary strain quantity): the volume average of the equivalent plastic strain over
  the material initially within 0.2 R0 of the axis and 0.02 L0 of the face (``block_average`` at the
  method's integration points, put by the method in ``solution.info["eps_p_block"]``; else the
  nodal field "eps_p" weighted by the nodal field "volume");
- eps_p_max: the largest point value (it does not converge: the face centre lifts off the wall
  between about 1 and 6 us, see below);
- energy fractions at t_end of E0 = 1/2 m v0^2 (239.8 J axisymmetric): kinetic, elastic, plastic
  dissipation, contact loss, and the balance residual (history columns "kinetic",
  "elastic_energy", "plastic_dissipation", "constraint_work" (= -contact loss), "balance").

References: an independent axisymmetric FEM implementation (mean-dilatation Q4, Jaumann rate,
kinematic frictionless wall) on 5 x 50 / 10 x 100 / 20 x 200 elements (issue 14 of this project):
L_f 21.470 / 21.466 / 21.462 mm (Richardson 21.46; literature 21.4-21.7), R_f 7.226 / 7.318 /
7.353 mm (Richardson about 7.37, order 1.4; literature 6.9-7.2, definitions differ), block strain
3.25 / 3.38 / 3.43 (Richardson 3.47), maximum strain 3.39 / 4.14 / 4.79 (not converging), energy at
80 us (20 x 200) plastic 99.49 %, elastic 0.17 %, kinetic 0.04 % of 239.81 J (the contact loss is the
remaining 0.30 %: the balance closes to 0.03 %). With the face held on the wall (lift_off = false):
L_f 21.43 / 21.42 / 21.415 mm, R_f 7.12 / 7.18 / 7.21 mm (``REFERENCE_NO_LIFT_OFF``).

``spurious_mode_indicator`` and ``block_average`` live in ``meshverify.indicators`` (the methods
that compute them at their own points import them there) and are re-exported here.
"""

from __future__ import annotations

from dataclasses import replace
from typing import ClassVar

import numpy as np

from ..geometry import QuadDomain
from ..indicators import block_average, spurious_mode_indicator
from ..problem import BoundaryCondition, Problem, Quantity, register_problem
from ..schema import Option

__all__ = ["TaylorBar", "REFERENCE", "REFERENCE_NO_LIFT_OFF", "block_average", "spurious_mode_indicator",
           "kinetic_energy0"]

#: the independent axisymmetric FEM figures (issue 14): per level 5 x 50, 10 x 100, 20 x 200 and Richardson
REFERENCE = {
    "final_length": {"levels": (21.470e-3, 21.466e-3, 21.462e-3), "extrapolated": 21.46e-3},
    "mushroom_radius": {"levels": (7.226e-3, 7.318e-3, 7.353e-3), "extrapolated": 7.37e-3},
    "eps_p_block": {"levels": (3.25, 3.38, 3.43), "extrapolated": 3.47},
    "eps_p_max": {"levels": (3.39, 4.14, 4.79), "extrapolated": float("nan")},
    "energy": {"plastic": 0.9949, "elastic": 0.0017, "kinetic": 0.0004, "contact_loss": 0.0030},
}
#: the same with lift_off = false (the face held on the wall)
REFERENCE_NO_LIFT_OFF = {
    "final_length": {"levels": (21.43e-3, 21.42e-3, 21.415e-3)},
    "mushroom_radius": {"levels": (7.12e-3, 7.18e-3, 7.21e-3)},
    "eps_p_max": {"levels": (3.14, 3.29, 3.32)},
}
_SOURCE = "independent axisymmetric FEM (mean-dilatation Q4, Jaumann, kinematic wall), issue 14"
def kinetic_energy0(R0: float, L0: float, v0: float, rho: float, axisymmetric: bool = True) -> float:
    """E0 = 1/2 m v0^2: m = rho pi R0^2 L0 (axisymmetric) or rho R0 L0 per unit thickness (the half plate)."""
    volume = np.pi * R0**2 * L0 if axisymmetric else R0 * L0
    return 0.5 * rho * volume * v0**2


def _final(history: dict, name: str) -> float:
    if name not in history:
        return float("nan")
    return float(np.asarray(history[name])[-1])


@register_problem
class TaylorBar(Problem):
    name = "taylor_bar"
    description = "Copper bar at 227 m/s on a rigid wall (Taylor 1948): final length, mushroom radius, plastic strain"
    kind = "elasticity"
    galerkin = False
    has_exact = False
    expected_rates: ClassVar[dict] = {}
    analyses: ClassVar[frozenset[str]] = frozenset({"explicit"})
    parameters: ClassVar[dict[str, Option]] = {
        "L0": Option("float", 32.4e-3, "initial length (m)", low=0.0),
        "R0": Option("float", 3.2e-3, "initial radius (m); the half width in plane strain", low=0.0),
        "v0": Option("float", 227.0, "impact speed towards the wall z = 0 (m/s)", low=0.0),
        "axisymmetric": Option("bool", True, "axisymmetric (r, z) bar; false: the plane-strain half plate"),
    }
    default_material: ClassVar[dict] = {"E": 117e9, "nu": 0.35, "plane": "strain", "rho": 8930.0}

    def build_domain(self) -> QuadDomain:
        return QuadDomain.box(0.0, float(self.params["R0"]), 0.0, float(self.params["L0"]))

    def boundary_conditions(self) -> list[BoundaryCondition]:
        return []  # the axis condition u_r = 0 is each method's (module docstring); the wall is an effect

    @property
    def symmetry_x(self) -> float | None:
        """x = 0 is the symmetry line of the plane-strain half plate (None in axisymmetry: the axis)."""
        return None if self.params["axisymmetric"] else 0.0

    def initial_velocity(self, x: np.ndarray) -> np.ndarray:
        v = np.zeros((len(x), 2))
        v[:, 1] = -float(self.params["v0"])
        return v

    def t_end(self) -> float:
        """80 us (Kamoulakos 1990): the bar is nearly at rest (effects.dynamics.t_end overrides it)."""
        return 80e-6

    @property
    def energy0(self) -> float:
        """1/2 m v0^2 of the bar (J; per unit thickness in plane strain)."""
        p = self.params
        return kinetic_energy0(float(p["R0"]), float(p["L0"]), float(p["v0"]), self.material.rho,
                               bool(p["axisymmetric"]))

    def block_strain(self, solution) -> float:
        """The block-averaged plastic strain: ``info["eps_p_block"]`` if the method gives it (at its
        integration points), else from the nodal fields "eps_p" and "volume"."""
        info = getattr(solution, "info", {}) or {}
        if "eps_p_block" in info:
            return float(info["eps_p_block"])
        f = getattr(solution, "fields", {})
        if "eps_p" not in f or "volume" not in f:
            return float("nan")
        return block_average(solution.nodes, f["volume"], f["eps_p"], float(self.params["R0"]),
                             float(self.params["L0"]))

    def quantities(self) -> list[Quantity]:
        E0 = self.energy0

        def current(s):
            return np.asarray(s.nodes, float)[:, :2] + np.asarray(s.values, float)[:, :2]

        def outer(s, axis):
            # the material surface: particle methods carry their particles dx/2 inside it
            return float(np.max(current(s)[:, axis])) + float((s.info or {}).get("surface_offset", 0.0))

        def frac(name, sign=1.0):
            return lambda s: sign * _final(s.history, name) / E0

        def balance(s):
            h = s.history
            if "balance" not in h:
                return float("nan")
            return float((np.asarray(h["balance"])[-1] - np.asarray(h["balance"])[0]) / E0)

        def indicator(s):
            # the same measure for every method: the solution's displacements at its own nodes or
            # particles against a linear fit to their neighbours, at the layout's median spacing
            from scipy.spatial import cKDTree

            X = np.asarray(s.nodes, float)[:, :2]
            d, _ = cKDTree(X).query(X, k=2)
            return spurious_mode_indicator(X, np.asarray(s.values, float)[:, :2], float(np.median(d[:, 1])))

        def eps_max(s):
            f = getattr(s, "fields", {})
            info = getattr(s, "info", {}) or {}
            return float(info.get("eps_p_max", np.max(f["eps_p"]) if "eps_p" in f else np.nan))

        wall = ("dynamics", "contact", "plasticity")
        ref, en = REFERENCE, REFERENCE["energy"]
        quantities = [
            Quantity("final_length", ref["final_length"]["extrapolated"], lambda s: outer(s, 1),
                     "final length L_f = largest z of the bar (m)", _SOURCE + ", Richardson", requires=wall),
            Quantity("mushroom_radius", ref["mushroom_radius"]["extrapolated"],
                     lambda s: outer(s, 0), "mushroom radius R_f = largest r (m)",
                     _SOURCE + ", Richardson", requires=wall),
            Quantity("eps_p_block", ref["eps_p_block"]["extrapolated"], self.block_strain,
                     "equivalent plastic strain averaged over R <= 0.2 R0, Z <= 0.02 L0 (primary)",
                     _SOURCE + ", Richardson", requires=wall),
            Quantity("eps_p_max", ref["eps_p_max"]["levels"][-1], eps_max,
                     "largest equivalent plastic strain (does not converge: the face centre lifts off)",
                     _SOURCE + ", 20 x 200 (not a converged value)", requires=wall),
            Quantity("energy_plastic", en["plastic"], frac("plastic_dissipation"), "plastic dissipation / E0",
                     _SOURCE + ", 20 x 200", requires=wall),
            Quantity("energy_elastic", en["elastic"], frac("elastic_energy"), "stored elastic energy / E0",
                     _SOURCE + ", 20 x 200", requires=wall),
            Quantity("energy_kinetic", en["kinetic"], frac("kinetic"), "kinetic energy / E0",
                     _SOURCE + ", 20 x 200", requires=wall),
            Quantity("energy_contact_loss", en["contact_loss"], frac("constraint_work", -1.0),
                     "kinetic energy removed by the wall / E0", _SOURCE + ", 20 x 200 (1 - the other parts)",
                     requires=wall),
            Quantity("energy_balance", 0.0, balance, "(H(t_end) - H(0)) / E0, H = K + U - W_ext - W_bc - W_c",
                     "conservation", requires=("dynamics",), tolerates=("contact", "plasticity")),
            Quantity("spurious_mode_indicator", None, indicator,
                     "relative rms of u_I minus a linear fit to its neighbours' u (order 1: checkerboard modes)",
                     "", requires=("dynamics",), tolerates=("contact", "plasticity")),
        ]
        if not self.axisymmetric:  # the plane-strain half plate: no independent reference, values only
            quantities = [q if q.name in ("energy_balance", "spurious_mode_indicator") else
                          replace(q, reference=None, source="") for q in quantities]
        return quantities
