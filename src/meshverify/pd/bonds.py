"""Bond families of peridynamics: CSR neighbour lists, exact partial volumes, pre-cracks, surface
correction.

Particles sit at the centres of square (cubic) cells of side dx (``meshverify.particles``). The family
of particle i is every particle j != i whose cell overlaps the horizon |x - x_i| <= delta; the
bond carries the *partial volume* beta_ij V_j, beta_ij = |cell_j intersect H_i| / |cell_j| computed
exactly in 1D (interval overlap) and 2D (area of square intersect disc in closed form); in 3D the
fraction of the cube inside the ball is integrated exactly along x and sampled on an n x n grid of
(y, z) midpoints (``partial_volume_3d``), once per distinct lattice offset of the family. The linear rule
beta = (delta + dx/2 - |xi|)/dx of Parks et al. (2008) makes plate errors grow under refinement
and no correction makes a 1D bar 4/3 too stiff at m = 3 (Seleson 2014, "Improved one-point
quadrature algorithms for two-dimensional peridynamic models based on analytical calculations").

Storage (directed bonds, both i->j and j->i kept): ``indptr`` (n + 1,), ``indices`` (nb,) the
neighbour j of each bond, ``length`` (nb,) |xi|, ``volume`` (nb,) beta_ij V_j. Bond b belongs to
particle i for indptr[i] <= b < indptr[i + 1]; ``owner`` (nb,) gives that i.

Pre-cracks: segments across which no bond is created (Silling & Askari 2005).

Surface correction (energy method, Madenci & Oterkus 2014, sec. 4.3), referenced to the
*continuum* strain energy: for each direction k a uniaxial strain u = eps x_k e_k gives the
particle's PD energy W_i^k and the continuum energy W^k = 1/2 C_kkkk eps^2; the particle factor is
g_i^k = W^k / W_i^k and the bond factor interpolates the mean of its two ends on an ellipse,
G_ij = ((n_x / gbar_x)^2 + (n_y / gbar_y)^2 [+ (n_z / gbar_z)^2])^(-1/2), gbar_k = (g_i^k + g_j^k) / 2
(the ellipsoid in 3D).
Referencing the continuum (not the interior PD energy) also removes the error of the discrete
interior stencil at fixed m (E_eff = 1.030 E at m = 3 with exact partial volumes) in C_1111; it leaves the
stencil's C_1122 / C_1111 = 0.3228 (bond-based, not 1/3), which the bond-based option
``stencil_correction = "isotropic"`` removes (``meshverify.pd.pmb``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import SceneError

__all__ = ["BondFamily", "build_bonds", "partial_volume_2d", "partial_volume_3d", "crosses", "surface_factors"]


@dataclass(frozen=True, eq=False)
class BondFamily:
    """Directed bonds of a particle set in CSR form (shapes in the module docstring)."""

    indptr: np.ndarray
    indices: np.ndarray
    length: np.ndarray
    volume: np.ndarray
    delta: float

    @property
    def n_bonds(self) -> int:
        return int(len(self.indices))

    @property
    def n_particles(self) -> int:
        return int(len(self.indptr) - 1)

    @property
    def owner(self) -> np.ndarray:
        """Particle i of each bond, shape (nb,)."""
        return np.repeat(np.arange(self.n_particles), np.diff(self.indptr))

    def direction(self, x: np.ndarray) -> np.ndarray:
        """Reference unit vectors n = xi / |xi| of every bond, shape (nb, dim)."""
        return (x[self.indices] - x[self.owner]) / self.length[:, None]

    def counts(self) -> np.ndarray:
        """Initial bonds per particle, shape (n,)."""
        return np.diff(self.indptr)


def _quarter_area(x: np.ndarray, y: np.ndarray, R: float) -> np.ndarray:
    """Area of {0 <= X <= x, 0 <= Y <= y, X^2 + Y^2 <= R^2} for x, y >= 0 (closed form)."""
    a = np.minimum(x, R)
    xc = np.sqrt(np.maximum(R * R - y * y, 0.0))  # where the circle crosses Y = y
    b = np.minimum(a, xc)

    def G(t):  # int_0^t sqrt(R^2 - s^2) ds
        return 0.5 * (t * np.sqrt(np.maximum(R * R - t * t, 0.0)) + R * R * np.arcsin(np.clip(t / R, -1.0, 1.0)))

    return y * b + G(a) - G(b)


def partial_volume_2d(cx: np.ndarray, cy: np.ndarray, dx: float, R: float) -> np.ndarray:
    """Fraction of the square [cx -+ dx/2] x [cy -+ dx/2] inside the disc |x| <= R, shape like cx.

    Inclusion-exclusion over the four corners with the signed quarter areas
    S(x, y) = sign(x) sign(y) A(|x|, |y|) (the disc is symmetric about both axes).
    """

    def S(x, y):
        return np.sign(x) * np.sign(y) * _quarter_area(np.abs(x), np.abs(y), R)

    h = 0.5 * dx
    x0, x1, y0, y1 = cx - h, cx + h, cy - h, cy + h
    area = S(x1, y1) - S(x0, y1) - S(x1, y0) + S(x0, y0)
    return np.clip(area / (dx * dx), 0.0, 1.0)


def partial_volume_3d(cx: np.ndarray, cy: np.ndarray, cz: np.ndarray, dx: float, R: float,
                      n_sub: int = 64) -> np.ndarray:
    """Fraction of the cube [cx -+ dx/2] x [cy -+ dx/2] x [cz -+ dx/2] inside the ball |x| <= R, shape (k,).

    beta = 1/dx^3 int int len([cx - dx/2, cx + dx/2] intersect [-a, a]) dy dz, a = sqrt(R^2 - y^2 - z^2):
    the chord along x is exact, the (y, z) face is sampled at the midpoints of an ``n_sub`` x ``n_sub``
    grid (sum over a family = 4/3 pi delta^3 to about 1e-5 at n_sub = 64, m = 3). Cost k n_sub^2.
    """
    cx, cy, cz = (np.abs(np.asarray(c, float)).ravel() for c in (cx, cy, cz))
    h = 0.5 * dx
    t = (np.arange(n_sub) + 0.5) / n_sub * dx - h  # sub-point offsets in [-h, h]
    y = cy[:, None, None] + t[None, :, None]
    z = cz[:, None, None] + t[None, None, :]
    a = np.sqrt(np.maximum(R * R - y * y - z * z, 0.0))
    lo, hi = (cx - h)[:, None, None], (cx + h)[:, None, None]
    chord = np.clip(np.minimum(hi, a) - np.maximum(lo, -a), 0.0, None)
    return np.clip(chord.mean(axis=(1, 2)) / dx, 0.0, 1.0)


def _partial_volume_3d_lattice(xi: np.ndarray, dx: float, R: float) -> np.ndarray:
    """``partial_volume_3d`` of bond vectors xi (nb, 3), computed once per distinct lattice offset
    xi / dx (integer on a cell-centred lattice; per bond otherwise), shape (nb,)."""
    q = xi / dx
    k = np.rint(q)
    if np.max(np.abs(q - k), initial=0.0) < 1e-6:
        keys, inverse = np.unique(np.abs(k).astype(np.int64), axis=0, return_inverse=True)
        frac = partial_volume_3d(keys[:, 0] * dx, keys[:, 1] * dx, keys[:, 2] * dx, dx, R)
        return frac[np.asarray(inverse).ravel()]
    out = np.empty(len(xi))
    for s in range(0, len(xi), 20000):
        out[s:s + 20000] = partial_volume_3d(xi[s:s + 20000, 0], xi[s:s + 20000, 1], xi[s:s + 20000, 2], dx, R)
    return out


def _partial_volume_1d(xi: np.ndarray, dx: float, R: float) -> np.ndarray:
    lo, hi = np.abs(xi) - 0.5 * dx, np.abs(xi) + 0.5 * dx
    return np.clip((np.minimum(hi, R) - lo) / dx, 0.0, 1.0)


def crosses(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """True where segment p-q (m, 2) properly intersects segment a-b ((2,) each), shape (m,).

    Orientation test: the end points of each segment lie on opposite sides of the other; touching
    counts as crossing so that no bond passes through a crack's end point.
    """

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    d1, d2 = orient(a, b, p), orient(a, b, q)
    d3, d4 = orient(p, q, a), orient(p, q, b)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0) & ~((d1 == 0) & (d2 == 0))


def build_bonds(x: np.ndarray, dx: float, delta: float, volume_correction: str = "exact",
                cracks: list[tuple[tuple[float, float], tuple[float, float]]] | None = None,
                cell_volume: float | None = None) -> BondFamily:
    """Bond family of particles ``x`` (n, dim) on a lattice of spacing ``dx`` with horizon ``delta``.

    volume_correction: "exact" (overlap of the neighbour's cell with the horizon), "linear"
    ((delta + dx/2 - |xi|)/dx clipped to [0, 1], Parks et al. 2008) or "none" (beta = 1 for
    |xi| <= delta). ``cell_volume``: V_j (default dx^dim). ``cracks``: segments no bond crosses.
    """
    x = np.ascontiguousarray(x, float)
    n, dim = x.shape
    if dim not in (1, 2, 3):
        raise SceneError("problem.dimension", dim, "1, 2 or 3", "is not supported by the peridynamics bonds")
    V = dx**dim if cell_volume is None else cell_volume
    reach = delta + (0.5 * dx * np.sqrt(dim) if volume_correction == "exact" else 0.5 * dx)
    tree = cKDTree(x)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    xi = x[j] - x[i]
    r = np.linalg.norm(xi, axis=1)
    if volume_correction == "exact":
        if dim == 1:
            beta = _partial_volume_1d(xi[:, 0], dx, delta)
        elif dim == 2:
            beta = partial_volume_2d(xi[:, 0], xi[:, 1], dx, delta)
        else:
            beta = _partial_volume_3d_lattice(xi, dx, delta)
    elif volume_correction == "linear":
        beta = np.clip((delta + 0.5 * dx - r) / dx, 0.0, 1.0)
    elif volume_correction == "none":
        beta = (r <= delta * (1 + 1e-12)).astype(float)
    else:
        raise SceneError("method.volume_correction", volume_correction, ("exact", "linear", "none"))
    keep = beta > 1e-12
    if cracks and dim == 2:
        for a, b in cracks:  # extended by 1e-6 dx at both ends, so that round-off cannot decide a tip bond
            a, b = np.asarray(a, float), np.asarray(b, float)
            t = (b - a) / np.linalg.norm(b - a) * 1e-6 * dx
            keep &= ~crosses(x[i], x[j], a - t, b + t)
    i, j, r, beta = i[keep], j[keep], r[keep], beta[keep]
    order = np.lexsort((j, i))
    i, j, r, beta = i[order], j[order], r[order], beta[order]
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(i, minlength=n), out=indptr[1:])
    return BondFamily(indptr=indptr, indices=j.astype(np.int64), length=r, volume=beta * V, delta=float(delta))


def surface_factors(x: np.ndarray, bonds: BondFamily, pd_energy, continuum_energy: float,
                    image: np.ndarray | None = None) -> np.ndarray:
    """Bond factors G (nb,) of the energy method (module docstring).

    ``pd_energy(k)``: PD strain energy density of every particle (n,) under the uniaxial strain
    eps = 1 in direction k; ``continuum_energy``: the continuum density for the same strain.
    ``image`` (n,): for image ghosts the index of the body particle they mirror (-1 otherwise); a
    ghost takes its image's factors, since it stands for the continuation of the body, not a surface.
    """
    dim = x.shape[1]
    g = np.column_stack([continuum_energy / pd_energy(k) for k in range(dim)])  # (n, dim)
    if image is not None:
        ghost = image >= 0
        g[ghost] = g[image[ghost]]
    i, j = bonds.owner, bonds.indices
    gbar = 0.5 * (g[i] + g[j])
    if dim == 1:
        return gbar[:, 0]
    n = bonds.direction(x)
    return 1.0 / np.sqrt(np.sum((n / gbar) ** 2, axis=1))
