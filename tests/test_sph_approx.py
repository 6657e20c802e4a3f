"""SPH kernel moments, the missing partition of unity, Shepard, and the three gradient forms."""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.kernels import SPH_KERNELS
from meshverify.sph import density, gradient, kernel_sum, shepard, sph_pairs


def _lattice(dim: int, n: int, dx: float = 1.0) -> np.ndarray:
    g = np.arange(n) * dx
    return np.stack(np.meshgrid(*[g] * dim, indexing="ij"), -1).reshape(-1, dim)


# smoothing length per kernel at which the lattice sums reach 1e-3 in 1D, 2D and 3D (measured
# deviations of sum V W - 1 at h = 1.3 dx: cubic 3.5e-3 in 1D, Wendland C2 1.0e-2 in 2D; the
# discrete sums of a compact kernel are only approximately one, better for wider kernels)
H_OVER_DX = {"cubic_spline": 2.0, "quintic_spline": 1.3, "wendland_c2": 2.5}


@pytest.mark.parametrize("kernel", SPH_KERNELS)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_moments_inside_a_regular_lattice(kernel, dim):
    n = {1: 41, 2: 25, 3: 15}[dim]
    x = _lattice(dim, n)
    p = sph_pairs(x, np.ones(len(x)), H_OVER_DX[kernel], kernel)
    centre = np.argmin(np.linalg.norm(x - (n - 1) / 2, axis=1))
    assert kernel_sum(p)[centre] == pytest.approx(1.0, abs=1e-3)
    first = kernel_sum(p, x - x[centre])[centre]  # sum_j V_j (x_j - x_i) W_ij
    assert np.abs(first).max() < 1e-3


def test_no_partition_of_unity_at_free_edges_and_shepard_restores_it():
    x = _lattice(2, 21)
    p = sph_pairs(x, np.ones(len(x)), 1.3)
    s = kernel_sum(p)
    edge = np.argmin(np.linalg.norm(x - [0, 10], axis=1))
    # the independent implementation measured 0.763 (edge) and 0.581 (corner), cubic spline, h = 1.3 dx
    assert s[edge] == pytest.approx(0.763, abs=1e-3) and s[0] == pytest.approx(0.581, abs=1e-3)
    assert np.allclose(shepard(p, np.ones(len(x))), 1.0, atol=1e-14)
    assert np.allclose(density(p, np.ones(len(x))), s)  # unit masses and volumes: rho = kernel sum


def test_gradient_forms_consistency():
    rng = np.random.default_rng(0)
    x = _lattice(2, 16, 0.1) + rng.uniform(-0.02, 0.02, (256, 2))
    p = sph_pairs(x, np.full(len(x), 0.01), 0.13)
    lin = 2 * x[:, 0] - 3 * x[:, 1] + 1
    exact = np.array([2.0, -3.0])
    # Randles-Libersky / Bonet-Lok correction: exact for linear fields everywhere, edges included
    assert np.abs(gradient(p, lin, "normalized") - exact).max() < 1e-10
    # the corrected form is exact for constants, the plain form is not
    const = np.full(len(x), 5.0)
    assert np.abs(gradient(p, const, "corrected")).max() < 1e-12
    assert np.abs(gradient(p, const, "plain")).max() > 1.0
    # at free edges the unnormalised forms miss the linear gradient by far
    assert np.abs(gradient(p, lin, "corrected") - exact).max() > 0.5
    vec = np.column_stack([lin, x[:, 0] ** 0 * 4.0])
    g = gradient(p, vec, "normalized")
    assert g.shape == (256, 2, 2) and np.abs(g[:, 0] - exact).max() < 1e-10 and np.abs(g[:, 1]).max() < 1e-10
