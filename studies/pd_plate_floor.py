"""Where the peridynamic plate-in-tension error comes from (issue 11, item 5): the figures of the PD floor analysis.

    python studies/pd_plate_floor.py [n ...]        # n = 1/dx, default 25 50 100 (200 takes minutes for LPS)

Prints, for m = delta/dx = 3, E = 1, plane stress, sigma = 1e-3:

1. the interior stencil's constants, measured on the plate system's centre particle from its PD energy
   density under uniform strains (u = eps x on every particle): E_eff / E, nu_eff, C_1212 / mu; and the
   error floor they alone give on the plate (the uniform field of a material with E_eff, nu_eff);
2. per variant and spacing, the relative nodal error sqrt(sum |u - u_exact|^2 / sum |u_exact|^2) over the
   body particles (FEM P2 equals u_exact to round-off: tests/test_pd.py), its share (of the squared error)
   in the strip of width delta along the free top edge, along the loaded edge, their corner and the rest;
   and the errors with u_x held at its exact value on x = L instead of the load layer ("end held") and with
   u_y held on the top as well ("all held": a patch test).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from meshverify.pd import solvers
from meshverify.pd.solvers import ExplicitPD, build_system
from meshverify.scene import scene_from_dict

VARIANTS = [
    ("bond", 1 / 3, {}),
    ("bond", 1 / 3, {"stencil_correction": "isotropic"}),
    ("bond", 1 / 3, {"stencil_correction": "isotropic", "load_layer": "row"}),
    ("bond", 1 / 3, {"stencil_correction": "isotropic", "surface_correction": "none"}),
    ("lps", 1 / 3, {}),
    ("lps", 1 / 3, {"load_layer": "row"}),
]


def plate(model: str, nu: float, h: float, held: tuple[str, ...] = (), **opts):
    scene = scene_from_dict({"problem": {"name": "plate_tension"}, "material": {"E": 1.0, "nu": nu, "plane": "stress"},
                             "nodes": {"spacing": h}, "method": {"name": "pd", "model": model, **opts}})
    prob = scene.build_problem()
    if held:
        comp = {"right": 0, "top": 1}
        bcs = [bc for bc in prob.boundary_conditions() if bc.part not in held]
        bcs += [prob.exact_dirichlet(part, components=(comp[part],)) for part in held]
        prob.boundary_conditions = lambda: bcs
    return prob, build_system(prob, h, dict(scene.method.options))


def solve(prob, system):
    u, _ = solvers.static_solve(system)
    body = system.particles.body
    x, u = system.x[body], u[body]
    ex = prob.exact_u(x)
    return x, u - ex, float(np.sqrt(np.sum((u - ex) ** 2) / np.sum(ex**2)))


def interior_constants(system) -> tuple[float, float, float]:
    x = np.ascontiguousarray(system.x)
    k = int(np.argmin(np.linalg.norm(x - [0.5, 0.5], axis=1)))
    pd = ExplicitPD(system)
    e = 1e-6

    def W(exx, eyy, exy=0.0):
        u = np.ascontiguousarray(x @ (e * np.array([[exx, exy], [exy, eyy]])).T)
        return pd.model.forces(x, u, pd.state)[1][k] / e**2

    C11, C22 = 2 * W(1, 0), 2 * W(0, 1)
    C12 = W(1, 1) - 0.5 * (C11 + C22)
    return (C11 - C12**2 / C22) / system.material.E, C12 / C22, 0.5 * W(0, 0, 1) / system.material.mu


def floor(prob, x, E_eff: float, nu_eff: float) -> float:
    s = float(prob.sigma)
    ex = prob.exact_u(x)
    biased = np.column_stack([s * x[:, 0] / E_eff, -nu_eff * s * x[:, 1] / E_eff])
    return float(np.sqrt(np.sum((biased - ex) ** 2) / np.sum(ex**2)))


def main(ns: list[int]) -> None:
    print(f"load average {os.getloadavg()[0]:.2f}")
    print("1. interior stencil (m = 3, exact partial volumes), measured at dx = 1/25")
    for model, nu, opts in VARIANTS:
        prob, system = plate(model, nu, 1 / 25, **opts)
        E, nu_eff, shear = interior_constants(system)
        x = system.x[system.particles.body]
        print(f"   {model} {opts}: E_eff/E = {E:.5f}, nu_eff = {nu_eff:.5f}, C1212/mu = {shear:.4f}, "
              f"floor on the plate {100 * floor(prob, x, E, nu_eff):.3f} %")
    print("2. errors (%) and shares of the squared error (top strip, load strip, corner, rest; width delta)")
    for model, nu, opts in VARIANTS:
        for n in ns:
            h = 1.0 / n
            t0 = time.perf_counter()
            prob, system = plate(model, nu, h, **opts)
            x, e, rel = solve(prob, system)
            d = system.bonds.delta
            top, load = x[:, 1] > 1 - d, x[:, 0] > 1 - d
            e2 = np.sum(e**2, axis=1)
            shares = [e2[m].sum() / e2.sum() for m in (top & ~load, load & ~top, top & load, ~top & ~load)]
            t = time.perf_counter() - t0
            held = [solve(*plate(model, nu, h, parts, **opts))[2] for parts in (("right",), ("right", "top"))]
            print(f"   {model} {opts} dx = 1/{n}: {100 * rel:.3f}  shares " + " / ".join(f"{s:.3f}" for s in shares)
                  + f"  end held {100 * held[0]:.3f}  all held {100 * held[1]:.2e}  ({t:.1f} s, load "
                  f"{os.getloadavg()[0]:.2f})", flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [25, 50, 100])
