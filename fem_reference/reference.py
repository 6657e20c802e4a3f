"""Reference values computed with the FEM reference: Cook's membrane and Richardson extrapolation.

Cook's membrane (Cook 1974): the panel with vertices (0, 0), (48, 44), (48, 60), (0, 44), clamped
on x = 0, total vertical shear F = 1 uniformly on the right edge, plane stress, E = 1, nu = 1/3.
The quantity is u_y(48, 52) (middle of the loaded edge). ``cooks_reference`` solves it on
n x n bilinear-mapped grids with n = 2^k n0 (exact halving of h) with P2 (each quad split into
two triangles) and Q2, and extrapolates each sequence from its finest three levels.

Richardson with the observed order: for values q1, q2, q3 on h, h/r, h/r^2,
p = log(|q1 - q2| / |q2 - q3|) / log r,  q* = q3 + (q3 - q2) / (r^p - 1).
The clamped corner (0, 44) (and (0, 0)) is a stress singularity, so p is below the smooth-field
order 2 k for P2/Q2 and must be observed, not assumed.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from meshverify.geometry import QuadDomain

from .mesh import mapped_grid, mesh_from_cells
from .solver import solve_on_mesh

__all__ = ["richardson", "cooks_reference", "cooks_problem", "COOKS_POINT"]

COOKS_POINT = (48.0, 52.0)


def richardson(values: Sequence[float], ratio: float = 2.0) -> dict[str, float]:
    """Extrapolate the last three of ``values`` (coarse to fine, h ratio ``ratio``).

    Returns {"value": q*, "order": p, "error_estimate": |q* - q3|}.
    """
    q1, q2, q3 = (float(v) for v in values[-3:])
    d1, d2 = q1 - q2, q2 - q3
    if d2 == 0.0 or d1 == 0.0 or np.sign(d1) != np.sign(d2):
        return {"value": q3, "order": float("nan"), "error_estimate": abs(d2)}
    p = float(np.log(abs(d1 / d2)) / np.log(ratio))
    q = q3 + (q3 - q2) / (ratio**p - 1.0)
    return {"value": float(q), "order": p, "error_estimate": float(abs(q - q3))}


def cooks_problem():
    """The registered ``cooks_membrane`` problem (F = 1, E = 1, nu = 1/3, plane stress)."""
    from meshverify.problem import make_problem

    return make_problem("cooks_membrane", {"F": 1.0})


def cooks_reference(
    levels: Sequence[int] = (8, 16, 32, 64, 128),
    elements: Sequence[str] = ("P2", "Q2"),
    solver: str = "direct",
) -> dict[str, Any]:
    """u_y(48, 52) of Cook's membrane on n x n grids (``levels`` = n per side, each twice the
    previous one), per element, with Richardson extrapolation from the finest three levels.

    Returns ``{"point": (48, 52), "levels": [...], "<element>": {"uy": [...], "n_dof": [...],
    "seconds": [...], "extrapolated": {value, order, error_estimate}}, ..., "value": mean of the
    extrapolated values, "spread": their difference}``.
    """
    levels = [int(n) for n in levels]
    if len(levels) < 3 or any(b != 2 * a for a, b in zip(levels, levels[1:], strict=False)):
        raise ValueError("cooks_reference needs >= 3 levels, each doubling the previous one")
    problem = cooks_problem()
    domain: QuadDomain = problem.domain  # type: ignore[assignment]
    point = np.array([COOKS_POINT])
    out: dict[str, Any] = {"point": COOKS_POINT, "levels": levels, "solver": solver}
    for element in elements:
        uy, ndof, secs = [], [], []
        for n in levels:
            t0 = time.perf_counter()
            pts, quads = mapped_grid(domain, n, n)
            mesh, _ = mesh_from_cells(pts, ("quad", quads), domain, element)
            sol = solve_on_mesh(problem, mesh, element, solver, spacing=float(np.sqrt(domain.area) / n))
            uy.append(float(sol.evaluate(point)[0, 1]))
            ndof.append(sol.n_dof)
            secs.append(time.perf_counter() - t0)
        out[element] = {"uy": uy, "n_dof": ndof, "seconds": secs, "extrapolated": richardson(uy)}
    ex = [out[e]["extrapolated"]["value"] for e in elements]
    out["value"] = float(np.mean(ex))
    out["spread"] = float(np.ptp(ex))
    return out
