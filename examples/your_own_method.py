"""Your own method: register linear FEM on the Delaunay triangulation, patch-test it (full run 3.2 s, --quick 3.7 s).

A method is a function ``solve(ctx) -> Solution`` plus a ``Method`` record that says what it can
run; ``meshverify.methods.register_method(Method(...))`` makes it available to every scene, study,
``meshverify methods`` and the capability checks, under its name. In a package of your own, put
the call in a function ``register()`` and name it in your pyproject::

    [project.entry-points."meshverify.methods"]
    delaunay_p1 = "your_package:register"

(that is how ``fem_reference`` registers "fem"); in a script, calling it is enough.

``ctx`` gives the validated scene, the problem (domain, material, boundary conditions, body force)
and the scene's node set; ``ctx.phase(name)`` times each phase for the result's ``timings``. The
solution must evaluate u_h and grad u_h at any point, because every method is measured by the same
rule: error norms on a fine quadrature of the exact domain.

The method here triangulates the scene's nodes (scipy's Delaunay), assembles linear triangles for
Poisson or elasticity, applies the Dirichlet data at the nodes and the Neumann data with a
two-point Gauss rule on the boundary edges. It then runs through the linear patch test on
perturbed and random nodes, where it must be exact to round-off, and a manufactured Poisson
solution, where its energy error falls like h.

    python examples/your_own_method.py [--quick]
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import Delaunay

import meshverify as mv
from meshverify.methods import Method, register_method
from meshverify.solution import Solution

NAME = "delaunay_p1"


def hat_gradients(x: np.ndarray, simplices: np.ndarray) -> np.ndarray:
    """Constant gradients (ne, 3, 2) of the three hat functions of each triangle."""
    e1, e2 = x[simplices[:, 1]] - x[simplices[:, 0]], x[simplices[:, 2]] - x[simplices[:, 0]]
    inv = np.linalg.inv(np.stack([e1, e2], axis=1))  # J^-1 with J = [e1 e2] as rows
    g12 = np.transpose(inv, (0, 2, 1))  # (ne, 2, 2): grad b1, grad b2
    return np.concatenate([-g12.sum(axis=1, keepdims=True), g12], axis=1)


class DelaunayP1(Solution):
    """u_h = sum_i N_i(x) u_i with the barycentric hat functions of the triangulation."""

    def __init__(self, tri: Delaunay, u: np.ndarray):
        self.method, self.tri, self._u = NAME, tri, u
        self.n_components = u.shape[1]
        self.dN = hat_gradients(tri.points, tri.simplices)

    @property
    def nodes(self) -> np.ndarray:
        return self.tri.points

    @property
    def values(self) -> np.ndarray:
        return self._u

    def _locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        simplex = self.tri.find_simplex(x, tol=1e-9)
        if np.any(simplex < 0):
            raise ValueError(f"{int(np.sum(simplex < 0))} points outside the triangulation")
        x0 = self.tri.points[self.tri.simplices[simplex, 0]]
        b12 = np.einsum("mkd,md->mk", self.dN[simplex, 1:], x - x0)  # the hats are linear: b = grad b . (x - x0)
        return simplex, np.column_stack([1.0 - b12.sum(axis=1), b12])

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        simplex, bary = self._locate(x)
        return np.einsum("mk,mkc->mc", bary, self._u[self.tri.simplices[simplex]])

    def gradient(self, x: np.ndarray) -> np.ndarray:
        simplex, _ = self._locate(x)
        return np.einsum("mkd,mkc->mcd", self.dN[simplex], self._u[self.tri.simplices[simplex]])


def solve(ctx) -> DelaunayP1:
    problem, nodes = ctx.problem, ctx.nodes
    x, nc = nodes.points, problem.n_components
    with ctx.phase("shape"):
        tri = Delaunay(x)
        dN = hat_gradients(x, tri.simplices)  # (ne, 3, 2)
        area = 0.5 * np.abs(np.linalg.det(np.stack([x[tri.simplices[:, 1]] - x[tri.simplices[:, 0]],
                                                     x[tri.simplices[:, 2]] - x[tri.simplices[:, 0]]], axis=1)))
    with ctx.phase("assemble"):
        n, ne = len(x), len(tri.simplices)
        dofs = (tri.simplices[:, :, None] * nc + np.arange(nc)).reshape(ne, 3 * nc)
        if nc == 1:  # Poisson: K_e = A dN dN^T
            Ke = area[:, None, None] * np.einsum("ekd,eld->ekl", dN, dN)
        else:  # plane elasticity: K_e = A B^T D B with Voigt strains (xx, yy, 2xy)
            B = np.zeros((ne, 3, 6))
            B[:, 0, 0::2], B[:, 1, 1::2] = dN[:, :, 0], dN[:, :, 1]
            B[:, 2, 0::2], B[:, 2, 1::2] = dN[:, :, 1], dN[:, :, 0]
            Ke = area[:, None, None] * np.einsum("eai,ab,ebj->eij", B, problem.material.D(), B)
        K = sp.coo_matrix((Ke.ravel(), (np.repeat(dofs, 3 * nc, axis=1).ravel(), np.tile(dofs, 3 * nc).ravel())),
                          shape=(n * nc, n * nc)).tocsr()
        f = np.zeros(n * nc)
        centroids = x[tri.simplices].mean(axis=1)
        np.add.at(f, dofs, np.repeat(area[:, None] / 3 * problem.body_force(centroids), 3, axis=0).reshape(ne, -1))
        fixed, u = np.zeros(n * nc, bool), np.zeros(n * nc)
        g, gw = np.array([0.5 - 0.5 / np.sqrt(3), 0.5 + 0.5 / np.sqrt(3)]), np.array([0.5, 0.5])
        for bc in problem.boundary_conditions():
            idx = nodes.boundary[bc.part]
            if bc.kind == "dirichlet":
                comps = range(nc) if bc.components is None else bc.components
                values = bc.value(x[idx])
                for c in comps:
                    fixed[idx * nc + c], u[idx * nc + c] = True, values[:, c]
            elif bc.kind == "neumann":  # edges between consecutive nodes along the part
                idx = idx[np.argsort(problem.domain.parts[bc.part].parameter(x[idx]))]
                a, b = x[idx[:-1]], x[idx[1:]]
                d = b - a
                length = np.linalg.norm(d, axis=1)
                normal = np.column_stack([d[:, 1], -d[:, 0]]) / length[:, None]  # outward: the loop is CCW
                for gq, wq in zip(g, gw, strict=True):
                    t = bc.value(a + gq * d, normal) * (wq * length)[:, None]  # (ne_b, nc)
                    for node, shape in ((idx[:-1], 1.0 - gq), (idx[1:], gq)):
                        np.add.at(f, (node[:, None] * nc + np.arange(nc)).ravel(), (shape * t).ravel())
    with ctx.phase("solve"):
        free = ~fixed
        rhs = f[free] - K[free][:, fixed] @ u[fixed]
        u[free] = spla.spsolve(K[free][:, free].tocsc(), rhs)
    return DelaunayP1(tri, u.reshape(n, nc))


def register() -> None:
    """What your package's entry point would name."""
    register_method(Method(name=NAME, solve=solve, options={}, kinds=frozenset({"poisson", "elasticity"}),
                           description="linear triangles on the Delaunay triangulation of the nodes (example)"))


def main(quick: bool = False) -> dict:
    register()
    results: dict[str, float] = {}
    print(f"method {NAME!r}, linear patch test (problem patch_linear): max nodal error, relative L2 error")
    for kind in ("perturbed", "random"):
        result = mv.run({"problem": {"name": "patch_linear"}, "method": {"name": NAME},
                         "nodes": {"kind": kind, "spacing": 0.25 if quick else 0.1, "seed": 1},
                         "outputs": {"vtu": False, "norms": ["l2", "max_abs", "energy"]}})
        if not result.ok:
            raise RuntimeError(f"{NAME} on {kind} nodes failed: {result.error}")
        results[f"patch_{kind}_max_abs"] = float(result.errors["max_abs"])
        print(f"  {kind:9s} nodes: n = {result.n_nodes:4d}  max |u - u_h| = {result.errors['max_abs']:.2e}"
              f"  l2 = {result.errors['l2']:.2e}")
    print("manufactured u = sin(3x) e^y + x y^2: energy error, which falls like h for linear triangles")
    energy = []
    spacings = (0.2, 0.1) if quick else (0.1, 0.05, 0.025)
    for h in spacings:
        result = mv.run({"problem": {"name": "manufactured", "u": "sin(3*x)*exp(y) + x*y**2"},
                         "method": {"name": NAME}, "nodes": {"kind": "grid", "spacing": h},
                         "outputs": {"vtu": False, "norms": ["energy"]}})
        energy.append(float(result.errors["energy"]))
        print(f"  h = {h:<6g} energy error = {energy[-1]:.3e}")
    results["energy_rate"] = float(np.log(energy[-2] / energy[-1]) / np.log(spacings[-2] / spacings[-1]))
    print(f"  observed rate on the finest pair: {results['energy_rate']:.2f}")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse node sets, a few seconds")
    main(quick=parser.parse_args().quick)
