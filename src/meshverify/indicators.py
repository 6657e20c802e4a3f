"""Measures that problems and methods share, so that neither imports the other for them.

- ``spurious_mode_indicator``: the relative rms of each node's displacement minus the value at that
  node of a linear least-squares fit to its neighbours (within 1.6 spacings, the node itself
  excluded): zero for any linear field, O(h^2) for a smooth one, order one where a checkerboard
  (hourglass, DNI zero-energy) pattern lives. The Taylor bar's quantity of that name, and the
  explicit RKPM run's diagnostic of it.
- ``block_average`` (and ``block_mask``): the volume average over the Taylor bar's block, the
  material initially within 0.2 R0 of the axis and 0.02 L0 of the face, the benchmark's primary
  strain measure; a method with integration points of its own (the FEM reference's Gauss points)
  computes it there, the problem from the nodal fields otherwise.
- ``growth_diagnosis``: the growth of a perturbation and its dominant Fourier mode (the tension
  block's quantities, and the SPH run's report of a tensile instability).
"""

from __future__ import annotations

import numpy as np

from .errors import SceneError

__all__ = ["spurious_mode_indicator", "block_average", "block_mask", "growth_diagnosis", "BLOCK_R", "BLOCK_Z"]

#: the Taylor bar's block: R <= BLOCK_R R0, Z - Z_face <= BLOCK_Z L0
BLOCK_R, BLOCK_Z = 0.2, 0.02


def block_mask(points: np.ndarray, R0: float, L0: float, z_face: float = 0.0) -> np.ndarray:
    """(m,) mask of reference points (m, 2) = (R, Z) in the block R <= 0.2 R0, Z - z_face <= 0.02 L0
    (boundaries included up to 1e-9 relative, so nodal points on the block's edges count)."""
    p = np.asarray(points, float)
    return (p[:, 0] <= BLOCK_R * R0 * (1 + 1e-9)) & (p[:, 1] - z_face <= BLOCK_Z * L0 * (1 + 1e-9))


def block_average(points: np.ndarray, weights: np.ndarray, values: np.ndarray, R0: float, L0: float,
                  z_face: float = 0.0) -> float:
    """sum_block w v / sum_block w over the points (m, 2) with weights (m,) and values (m,) in the
    block (``block_mask``); nan when no point lies in it."""
    mask = block_mask(points, R0, L0, z_face)
    w = np.asarray(weights, float)[mask]
    if not len(w) or np.sum(w) <= 0:
        return float("nan")
    return float(np.sum(w * np.asarray(values, float)[mask]) / np.sum(w))


def spurious_mode_indicator(X: np.ndarray, u: np.ndarray, spacing: float, radius: float = 1.6) -> float:
    """sqrt(sum_I |u_I - p_I(X_I)|^2) / sqrt(sum_I |u_I - mean(u)|^2), where p_I is the linear
    least-squares fit a + B (X - X_I) to the displacements of the neighbours J != I with
    |X_J - X_I| <= radius * spacing (equal weights). X, u (n, 2); returns a float >= 0.

    A linear field gives 0 (round-off), a smooth field O((h / L)^2), a checkerboard u_I = (-1)^(i+j) e
    about 1 (and more): the indicator of spurious zero-energy modes. Stacked 3 x 3 normal equations,
    one per node (no Python loop over nodes); a node with fewer than 3 non-collinear neighbours is
    compared with the mean of its neighbours instead.
    """
    from scipy.spatial import cKDTree

    X = np.asarray(X, float)
    u = np.asarray(u, float).reshape(len(X), -1)
    if not (spacing > 0):
        raise SceneError("spacing", spacing, "a number > 0")
    pairs = cKDTree(X).query_pairs(radius * spacing, output_type="ndarray")
    if not len(pairs):
        return float("nan")
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    n = len(X)
    d = (X[j] - X[i]) / spacing  # (m, 2), scaled for conditioning
    basis = np.column_stack([np.ones(len(i)), d])  # (m, 3): fit a + b . d
    A = np.zeros((n, 3, 3))
    np.add.at(A, i, basis[:, :, None] * basis[:, None, :])
    rhs = np.zeros((n, 3, u.shape[1]))
    np.add.at(rhs, i, basis[:, :, None] * u[j][:, None, :])
    count = A[:, 0, 0]
    ok = np.linalg.cond(A) < 1e8
    fit = np.zeros_like(u)
    if ok.any():
        fit[ok] = np.linalg.solve(A[ok], rhs[ok])[:, 0, :]
    bad = ~ok & (count > 0)
    fit[bad] = rhs[bad, 0, :] / count[bad, None]
    has = count > 0
    res = (u - fit)[has]
    ref = u[has] - u[has].mean(axis=0)
    den = float(np.sqrt(np.sum(ref * ref)))
    return float(np.sqrt(np.sum(res * res)) / den) if den > 0 else float("nan")


def growth_diagnosis(t: np.ndarray, rms: np.ndarray, X: np.ndarray, u: np.ndarray, spacing: float) -> dict:
    """Growth of a perturbation and its dominant mode.

    t, rms: history of the rms deviation from the lattice; X (n, 2) lattice positions, u (n, 2)
    final displacements (mean removed here). Returns the growth factor rms(t_end) / rms(0); the
    e-folding rate of an exponential fitted (log rms linear in t) to the growth phase, the samples
    between 2 rms(0) and half the largest rms (before a growing mode saturates), or to the last
    half of the run when there is no such phase; ``exponential`` when the factor exceeds 2 and the
    fit explains > 90 % of the variance of log rms there; and the dominant Fourier mode of u on
    the lattice: |k| components in units of pi / dx and the longitudinal share |k.U|^2 / (|k|^2 |U|^2)
    (1 = particles moving along k, as in the pairing mode)."""
    t, rms = np.asarray(t, float), np.asarray(rms, float)
    factor = float(rms[-1] / rms[0])
    peak = int(np.argmax(rms))
    window = (rms >= 2 * rms[0]) & (rms <= 0.5 * rms[peak]) & (np.arange(len(t)) < peak)
    if window.sum() < 5:
        window = t >= 0.5 * t[-1]
    y = np.log(rms[window])
    coef = np.polyfit(t[window], y, 1)
    r2 = 1.0 - (y - np.polyval(coef, t[window])).var() / max(y.var(), 1e-300)
    ij = np.rint((X - X.min(axis=0)) / spacing).astype(int)
    nx, ny = ij.max(axis=0) + 1
    grid = np.zeros((nx, ny, 2))
    grid[ij[:, 0], ij[:, 1]] = u - u.mean(axis=0)
    U = np.fft.fft2(grid, axes=(0, 1))
    power = (np.abs(U) ** 2).sum(axis=2)
    power[0, 0] = 0.0
    a, b = np.unravel_index(np.argmax(power), power.shape)
    k = np.array([2 * np.fft.fftfreq(nx)[a], 2 * np.fft.fftfreq(ny)[b]])  # units of pi/dx
    Uk = U[a, b]
    long_share = float(np.abs(k @ Uk) ** 2 / max((k @ k) * np.sum(np.abs(Uk) ** 2), 1e-300))
    return {"growth_factor": factor, "growth_rate": float(coef[0]), "exponential": bool(factor > 2 and r2 > 0.9),
            "window": [float(t[window][0]), float(t[window][-1])],
            "mode_k": [float(abs(k[0])), float(abs(k[1]))], "mode_longitudinal_share": long_share,
            "mode": "longitudinal" if long_share > 0.5 else "transverse"}
