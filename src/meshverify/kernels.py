"""Window functions and SPH kernels, any dimension, with radial derivatives.

Two families share the code:

- RK windows ``phi_a(z)`` of the normalised distance z = r / a (support z < 1), unnormalised,
  as RKPM uses them (Chen et al. 1996; RKPM2D, Huang et al. 2020):
  cubic B-spline  2/3 - 4z^2 + 4z^3 (z <= 1/2), 4/3 - 4z + 4z^2 - 4/3 z^3 (1/2 < z <= 1);
  quintic B-spline (support 1, scaled from the six-knot spline);
  the seed's cubic spline, mapped to z = q/2 (so its support 2h becomes a).
- SPH kernels ``W(r, h)`` normalised to unit integral in 1D, 2D and 3D (q = r/h):
  cubic spline (Monaghan & Lattanzio 1985; the seed) alpha {1 - 1.5q^2 + 0.75q^3 (q<=1);
  0.25 (2-q)^3 (1<=q<=2)}, alpha = 2/(3h), 10/(7 pi h^2), 1/(pi h^3);
  quintic spline (Morris et al. 1997, support 3h) alpha {(3-q)^5 - 6(2-q)^5 + 15(1-q)^5},
  alpha = 1/(120h), 7/(478 pi h^2), 1/(120 pi h^3) (checked by exact integration; the
  3/(359 pi) often quoted for 3D does not integrate to 1);
  Wendland C2 (Wendland 1995, support 2h; Dehnen & Aly 2012): 1D alpha (1-q/2)^3 (1.5q+1),
  alpha = 5/(8h); 2D and 3D alpha (1-q/2)^4 (2q+1), alpha = 7/(4 pi h^2), 21/(16 pi h^3).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Window", "SPHKernel", "WINDOWS", "window", "KERNELS", "SPH_KERNELS", "sph_kernel", "sph_support",
           "WINDOW_IDS", "window_scalar", "SPH_KERNEL_CODES", "sph_shape_scalar"]

Radial = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _cubic_bspline(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    z = np.abs(z)
    inner = z <= 0.5
    outer = (z > 0.5) & (z < 1.0)
    f = np.where(inner, 2 / 3 - 4 * z**2 + 4 * z**3, 0.0)
    f = np.where(outer, 4 / 3 - 4 * z + 4 * z**2 - 4 / 3 * z**3, f)
    df = np.where(inner, -8 * z + 12 * z**2, 0.0)
    df = np.where(outer, -4 + 8 * z - 4 * z**2, df)
    return f, df


def _quintic_bspline(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # the quintic B-spline (3-q)^5 - 6(2-q)^5 + 15(1-q)^5 on q = 3z, divided by its value 66 at 0
    q = 3.0 * np.abs(z)
    f = np.zeros_like(q)
    df = np.zeros_like(q)
    for c, k in ((1.0, 3.0), (-6.0, 2.0), (15.0, 1.0)):
        m = q < k
        f = f + np.where(m, c * (k - q) ** 5, 0.0)
        df = df + np.where(m, -5 * c * (k - q) ** 4, 0.0)
    return f / 66.0, 3.0 * df / 66.0


def _seed_cubic(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # the seed's cubic spline without normalisation, q = 2z
    q = 2.0 * np.abs(z)
    inner = q <= 1.0
    outer = (q > 1.0) & (q < 2.0)
    f = np.where(inner, 1 - 1.5 * q**2 + 0.75 * q**3, 0.0)
    f = np.where(outer, 0.25 * (2 - q) ** 3, f)
    df = np.where(inner, -3 * q + 2.25 * q**2, 0.0)
    df = np.where(outer, -0.75 * (2 - q) ** 2, df)
    return f, 2.0 * df


@dataclass(frozen=True)
class Window:
    """An RK window: ``function(z) -> (phi, dphi/dz)`` (numpy, z = r / a, zero for z >= 1) and the
    id ``code`` of the same window in the compiled ``window_scalar(z, code)``."""

    name: str
    formula: str
    function: Radial
    code: int

    def __call__(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.function(z)


#: the RK windows by name: one record each (numpy form and compiled id)
WINDOWS: dict[str, Window] = {w.name: w for w in (
    Window("cubic_bspline", "2/3 - 4z^2 + 4z^3 (z <= 1/2), 4/3 - 4z + 4z^2 - 4/3 z^3 (z <= 1)", _cubic_bspline, 0),
    Window("quintic_bspline", "the six-knot quintic B-spline on q = 3z, / 66", _quintic_bspline, 1),
    Window("cubic_spline", "the seed's cubic spline on q = 2z, unnormalised", _seed_cubic, 2),
)}


def window(name: str) -> Radial:
    """RK window ``z -> (phi(z), dphi/dz(z))`` for z = r/a >= 0, zero for z >= 1."""
    return WINDOWS[name].function


# ---- SPH kernels ---------------------------------------------------------------------------------

def _cubic_shape(q: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    f, df = _seed_cubic(q / 2.0)
    return f, df / 2.0


def _quintic_shape(q: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    f, df = _quintic_bspline(q / 3.0)
    return 66.0 * f, 66.0 * df / 3.0


def _wendland_shape(q: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.clip(1.0 - q / 2.0, 0.0, None)
    if dim == 1:
        return t**3 * (1.5 * q + 1), -1.5 * t**2 * (1.5 * q + 1) + 1.5 * t**3
    return t**4 * (2 * q + 1), -2 * t**3 * (2 * q + 1) + 2 * t**4


@dataclass(frozen=True)
class SPHKernel:
    """An SPH kernel W(r, h) = alpha_dim / h^dim f(r / h): support (in h), the normalisation
    alpha per dimension (unit integral over R^dim), the numpy shape ``shape(q, dim) -> (f, df/dq)``
    and the id ``code`` of the same shape in the compiled ``sph_shape_scalar(code, q)`` (2D)."""

    name: str
    support: float
    alpha: dict[int, float]
    shape: Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray]]
    code: int


#: the SPH kernels by name: one record each
KERNELS: dict[str, SPHKernel] = {k.name: k for k in (
    SPHKernel("cubic_spline", 2.0, {1: 2 / 3, 2: 10 / (7 * np.pi), 3: 1 / np.pi}, _cubic_shape, 0),
    SPHKernel("quintic_spline", 3.0, {1: 1 / 120, 2: 7 / (478 * np.pi), 3: 1 / (120 * np.pi)}, _quintic_shape, 1),
    SPHKernel("wendland_c2", 2.0, {1: 5 / 8, 2: 7 / (4 * np.pi), 3: 21 / (16 * np.pi)}, _wendland_shape, 2),
)}
SPH_KERNELS = tuple(KERNELS)


def sph_support(name: str) -> float:
    """Support radius in units of h."""
    return KERNELS[name].support


def sph_kernel(name: str, r: np.ndarray, h: float | np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """W(r, h) and dW/dr for an SPH kernel in ``dim`` dimensions (unit integral over R^dim)."""
    h = np.asarray(h, float)
    q = np.asarray(r, float) / h
    kernel = KERNELS[name]
    f, df = kernel.shape(q, dim)
    alpha = kernel.alpha[dim] / h**dim
    return alpha * f, alpha * df / h


# ---- compiled scalar forms for numba pair loops ---------------------------------------------------
#: compiled-window ids for the numba kernels (same windows as ``window``)
WINDOW_IDS = {name: w.code for name, w in WINDOWS.items()}


@njit(cache=True)
def window_scalar(z: float, kind: int) -> tuple[float, float]:
    """Same windows as meshverify.kernels.WINDOWS, scalar and compiled: (phi(z), dphi/dz)."""
    if z >= 1.0:
        return 0.0, 0.0
    if kind == 0:
        if z <= 0.5:
            return 2.0 / 3.0 - 4.0 * z * z + 4.0 * z**3, -8.0 * z + 12.0 * z * z
        return 4.0 / 3.0 - 4.0 * z + 4.0 * z * z - 4.0 / 3.0 * z**3, -4.0 + 8.0 * z - 4.0 * z * z
    if kind == 1:
        q = 3.0 * z
        f = (3.0 - q) ** 5
        df = -5.0 * (3.0 - q) ** 4
        if q < 2.0:
            f -= 6.0 * (2.0 - q) ** 5
            df += 30.0 * (2.0 - q) ** 4
        if q < 1.0:
            f += 15.0 * (1.0 - q) ** 5
            df -= 75.0 * (1.0 - q) ** 4
        return f / 66.0, 3.0 * df / 66.0
    q = 2.0 * z
    if q <= 1.0:
        return 1.0 - 1.5 * q * q + 0.75 * q**3, 2.0 * (-3.0 * q + 2.25 * q * q)
    return 0.25 * (2.0 - q) ** 3, 2.0 * (-0.75 * (2.0 - q) ** 2)


#: compiled SPH kernel codes for the numba pair loops (same kernels as ``sph_kernel``)
SPH_KERNEL_CODES = {name: k.code for name, k in KERNELS.items()}


@njit(cache=True)
def sph_shape_scalar(code: int, q: float) -> tuple[float, float]:
    """Unnormalised 2D SPH kernel f(q) and df/dq, q = r / h (``sph_kernel`` = alpha / h^2 f):
    the seed's cubic spline (support 2) and the quintic spline (support 3) are the RK windows
    rescaled, Wendland C2 (support 2) is t^4 (2q + 1) with t = 1 - q/2."""
    if code == 0:
        f, df = window_scalar(0.5 * q, 2)
        return f, 0.5 * df
    if code == 1:
        f, df = window_scalar(q / 3.0, 1)
        return 66.0 * f, 22.0 * df
    if q < 2.0:
        t = 1.0 - 0.5 * q
        return t ** 4 * (2.0 * q + 1.0), -2.0 * t ** 3 * (2.0 * q + 1.0) + 2.0 * t ** 4
    return 0.0, 0.0
