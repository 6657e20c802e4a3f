"""Zero-energy and low-energy modes of a free body.

Two measurements, for a scene whose problem has no essential boundary conditions:

1. Exact zero modes: the lowest eigenpairs of K phi = lam M phi (scipy eigsh, shift-invert just
   below zero); eigenvalues below ``rel_tol`` times the largest are zero modes; minus the rigid
   modes (3 in 2D elasticity, 1 for a pure-Neumann Poisson problem) they are spurious.
2. Stability ratio: the generalised eigenvalues r of K_scheme v = r K_ref v on the complement of
   the rigid modes, K_ref integrating the same shape functions accurately. r_min << 1 means some
   pattern deforms almost for free; r_min falling with h is the signature of spurious low-energy
   modes (Puso, Chen, Zywicz & Elmer 2008). Both matrices are singular on the rigid modes, so
   eps M is added to both (eps = 1e-9 lam_max): the rigid modes move to r = 1 and are dropped by
   their projection on R; every other ratio changes by about eps / lam_ref, below 1e-5 on the
   grids used here. r_max > 1 means the scheme over-stiffens some pattern.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .context import RunContext
from .errors import SceneError
from .methods import available_methods, get_method
from .nodes import make_nodes
from .scene import Scene

__all__ = ["analyse_modes", "oscillation_share"]


def oscillation_share(points: np.ndarray, vec: np.ndarray, spacing: float) -> float | None:
    """Share of a mode's spectral power above half the grid's Nyquist wave number (in x or y).

    The nodal coefficients of each component are laid on the (i, j) grid and transformed with a
    DCT-II; a smooth mode scores near 0, saw-tooth and checkerboard patterns near 1. None for
    node sets that are not a regular grid.
    """
    from scipy.fft import dctn

    ij = np.round((points - points.min(axis=0)) / spacing).astype(int)
    nx, ny = ij.max(axis=0) + 1
    if nx * ny != len(points) or not np.allclose(ij * spacing + points.min(axis=0), points, atol=1e-9 * spacing):
        return None
    total = high = 0.0
    for comp in vec.reshape(-1, len(points)):
        grid = np.zeros((nx, ny))
        grid[ij[:, 0], ij[:, 1]] = comp
        power = dctn(grid, norm="ortho") ** 2
        kx, ky = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        total += power.sum()
        high += power[(kx >= nx / 2) | (ky >= ny / 2)].sum()
    return float(high / total) if total > 0 else 0.0


def analyse_modes(scene: Scene, k: int = 10, rel_tol: float = 1e-8) -> dict[str, Any]:
    """Zero-mode count and stability ratios of the scene's method on its (free) problem."""
    method = get_method(scene.method.name)
    if method.free_operators is None:
        have = sorted(n for n, m in available_methods().items() if m.free_operators is not None)
        raise SceneError("method.name", method.name, have, "has no mode analysis")
    problem = scene.build_problem()
    if problem.boundary_conditions() and any(bc.kind == "dirichlet" for bc in problem.boundary_conditions()):
        raise SceneError("problem.name", problem.name, "a free-floating problem such as 'free_square'",
                         "has essential boundary conditions; modes are analysed on a free body")
    ctx = RunContext(scene=scene, problem=problem, nodes=None)
    ns = scene.nodes
    with ctx.phase("nodes"):
        ctx.nodes = make_nodes(problem.domain, ns.kind, ns.spacing, ns.jitter, ns.seed, ns.file)
    ops = method.free_operators(ctx)
    K, M, K_ref, R = ops["K"], ops["M"], ops["K_ref"], ops["rigid"]
    n_rigid = R.shape[1]
    ndof = K.shape[0]
    kk = min(k + n_rigid, ndof - 2)
    with ctx.phase("solve"):
        lam_max = float(spla.eigsh(K, k=1, M=M, which="LA", return_eigenvectors=False, tol=1e-6)[0])
        shift = -1e-6 * lam_max
        lam, vecs = spla.eigsh(K, k=kk, M=M, sigma=shift, which="LM")
        order = np.argsort(lam)
        lam, vecs = lam[order], vecs[:, order]
        n_zero = int(np.sum(lam < rel_tol * lam_max))
        eps = 1e-9 * lam_max
        A, B = sp.csc_matrix(K + eps * M), sp.csc_matrix(K_ref + eps * M)
        kr = min(k + n_rigid, ndof - 2)
        r_low, r_vecs = spla.eigsh(A, k=kr, M=B, sigma=0.0, which="LM")
        idx = np.argsort(r_low)
        r_low, r_vecs = r_low[idx], r_vecs[:, idx]
        # the rigid directions sit at r = 1: drop the vectors that lie in span(R)
        Q, _ = np.linalg.qr(R)
        in_rigid = np.linalg.norm(Q.T @ r_vecs, axis=0) / np.linalg.norm(r_vecs, axis=0) > 0.99
        ratios, ratio_vecs = r_low[~in_rigid], r_vecs[:, ~in_rigid]
        r_max = float(spla.eigsh(A, k=1, M=B, which="LA", return_eigenvectors=False, tol=1e-8)[0])
    pts = ctx.nodes.points
    shares = [oscillation_share(pts, ratio_vecs[:, j], ns.spacing) for j in range(min(3, ratio_vecs.shape[1]))]
    return {
        "scene": scene.to_dict(),
        "method": method.name,
        "n_nodes": len(pts),
        "n_dof": ndof,
        "h": ns.spacing,
        "n_zero": n_zero,
        "n_rigid": n_rigid,
        "n_spurious": n_zero - n_rigid,
        "eigenvalues": [float(v) for v in lam],
        "eigenvalue_max": lam_max,
        "energy_ratio_min": float(ratios[0]),
        "energy_ratio_max": r_max,
        "energy_ratios": [float(v) for v in ratios[:k]],
        "oscillation_share": shares,
        "timings": dict(ctx.timings),
        "lowest_mode": ratio_vecs[:, 0].reshape(problem.n_components, -1).T.tolist(),
        "nodes": pts.tolist(),
    }
