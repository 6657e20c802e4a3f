"""RKPM with SCNI against FEM P2 on your own manufactured Poisson solution (full run 2.1 s, --quick 1.5 s).

The problem ``manufactured`` takes any sympy expression ``u`` in x and y (``ux`` and ``uy`` for
elasticity); meshverify derives the source term and the Neumann data symbolically, so the exact
solution is known everywhere and the error norms are true errors, computed on a fine quadrature of
the domain that is the same for every method. Here u = sin(3x) e^y + x y^2 on the unit square,
with Dirichlet data on the left and bottom edges and the exact flux on the right and top edges.

Both methods run on the same regular grid of nodes at each spacing (FEM builds its mesh from them).
The energy error of linear-basis RKPM with stabilized conforming nodal integration (SCNI, Chen et
al. 2001) falls like h^1; quadratic FEM falls like h^2. The observed rate between two spacings is
log(e1 / e2) / log(h1 / h2). On perturbed nodes (``"kind": "perturbed"``) SCNI's energy error is
pre-asymptotic at these spacings (see reports/poisson_convergence/): try it.

    python examples/rkpm_scni_vs_fem_p2_manufactured.py [--quick]
"""

from __future__ import annotations

import argparse
import math

import meshverify as mv

U = "sin(3*x)*exp(y) + x*y**2"
METHODS = {"rkpm-scni": {"name": "rkpm", "integration": "scni", "basis": 1, "support": 2.0},
           "fem-P2": {"name": "fem", "element": "P2"}}


def scene(method: dict, spacing: float) -> dict:
    return {"problem": {"name": "manufactured", "u": U, "dirichlet": ["left", "bottom"]},
            "method": method, "nodes": {"kind": "grid", "spacing": spacing},
            "outputs": {"vtu": False, "norms": ["l2", "h1", "energy"]}}


def main(quick: bool = False) -> dict:
    spacings = (0.2, 0.1) if quick else (0.1, 0.05, 0.025)
    energy: dict[str, list[float]] = {}
    print(f"u = {U}; energy error (relative) per spacing, and the observed rate between levels")
    for label, method in METHODS.items():
        energy[label] = []
        for h in spacings:
            result = mv.run(scene(method, h))
            if not result.ok:
                raise RuntimeError(f"{label} at h = {h} failed: {result.error}")
            energy[label].append(float(result.errors["energy"]))
            print(f"  {label:10s} h = {h:<6g} n_dof = {result.n_dof:5d}  energy error = {energy[label][-1]:.3e}")
    rates = {label: [math.log(e[i] / e[i + 1]) / math.log(spacings[i] / spacings[i + 1]) for i in range(len(e) - 1)]
             for label, e in energy.items()}
    for label, r in rates.items():
        print(f"  {label:10s} observed rates: {', '.join(f'{x:.2f}' for x in r)}")
    return {"spacings": list(spacings), "energy": energy, "rates": rates}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse spacings, a few seconds")
    main(quick=parser.parse_args().quick)
