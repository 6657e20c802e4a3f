"""Dynamics reference: the clamped cantilever plate ("oscillating plate" of Gray, Monaghan & Swift 2001).

Problem: the plate [0, L] x [-H/2, H/2] (defaults L = 0.2, H = 0.02, rho = 1000, E = 2e6,
nu = 0.3975), clamped on x = 0 (u_x = u_y = 0), every other edge traction free, no load, unit
thickness, 2D linear elasticity in plane strain or plane stress with the Voigt (xx, yy, xy)
engineering-shear matrix

- plane stress: D = E/(1-nu^2) [[1, nu, 0], [nu, 1, 0], [0, 0, (1-nu)/2]];
- plane strain: D = [[lam+2mu, lam, 0], [lam, lam+2mu, 0], [0, 0, mu]],
  lam = E nu/((1+nu)(1-2nu)), mu = E/(2(1+nu)).

Discretisation: skfem ``MeshTri.init_tensor`` with ``n_thick`` cells through the thickness and
nx = round(n_thick L / H) along the length (square cells split into two triangles), Lagrange
P1 | P2 vector elements; stiffness K = int eps(v)^T D eps(u) dx and consistent mass
M = int rho u . v dx (both (N, N), skfem's interleaved vector numbering dof = 2 s + component).
The clamped dofs (every dof located on x = 0) are removed before solving.

- ``cantilever_modes``: K phi = omega^2 M phi on the free dofs, scipy ``eigsh`` shift-invert
  about sigma = 0 (the lowest modes).
- ``cantilever_transient``: implicit Newmark, average acceleration (beta = 1/4, gamma = 1/2),
  from u = 0 and the initial velocity (0, vy0(x)); M a + K u = 0 so a_0 = 0. For a linear
  undamped system this scheme conserves E = 1/2 v^T M v + 1/2 u^T K u exactly (up to round-off);
  its period elongation is T_h / T = 1 + (omega dt)^2 / 12 + O(dt^4).
- ``thin_plate_period``: Euler-Bernoulli clamped-free beam, omega_1 = (k_1 L)^2 sqrt(E' I / (rho A
  L^4)), k_1 L = 1.8751041, I = H^3/12, A = H, E' = E/(1-nu^2) (plane strain) or E (plane stress).
- ``first_mode_shape``: the Euler-Bernoulli first mode shape, normalised to 1 at the tip.

Reference: J. P. Gray, J. J. Monaghan, R. P. Swift, "SPH elastic dynamics", Comput. Methods Appl.
Mech. Engrg. 190 (2001) 6641-6662 (section on the oscillating plate).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from numbers import Integral, Real
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh, splu
from skfem import Basis, BilinearForm, ElementTriP1, ElementTriP2, ElementVector, MeshTri, asm

from meshverify.errors import SceneError, SolveError
from meshverify.material import Material

from .solver import _elasticity_form, _load

__all__ = [
    "EB_K1L",
    "PLANES",
    "DYNAMICS_ELEMENTS",
    "plate_D",
    "cantilever_modes",
    "cantilever_transient",
    "thin_plate_period",
    "first_mode_shape",
    "crossing_period",
]

EB_K1L = 1.8751041  # first root of cos(kL) cosh(kL) = -1 (clamped-free beam)
PLANES = ("strain", "stress")
DYNAMICS_ELEMENTS = ("P1", "P2")
NEWMARK_BETA = 0.25
NEWMARK_GAMMA = 0.5

_ELEMENTS = {"P1": ElementTriP1, "P2": ElementTriP2}


# ---- input checks -------------------------------------------------------------------------
def _check_positive(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value) or value <= 0:
        raise SceneError(key, value, "a finite number > 0")
    return float(value)


def _check_count(key: str, value: Any, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < low:
        raise SceneError(key, value, f"an integer >= {low}")
    return int(value)


def _check_material(L: float, H: float, E: float, nu: float, rho: float, plane: str) -> tuple[float, ...]:
    if plane not in PLANES:
        raise SceneError("plane", plane, PLANES)
    L, H, E, rho = (_check_positive(k, v) for k, v in (("L", L), ("H", H), ("E", E), ("rho", rho)))
    if isinstance(nu, bool) or not isinstance(nu, Real) or not -1.0 < nu < 0.5:
        raise SceneError("nu", nu, "a number with -1 < nu < 0.5")
    return L, H, E, float(nu), rho


def plate_D(E: float, nu: float, plane: str) -> np.ndarray:
    """Voigt (xx, yy, xy; engineering shear) elasticity matrix (3, 3) for ``plane`` in strain | stress:
    the one of ``meshverify.material.Material.D`` (plane stress E/(1-nu^2) [[1, nu, 0], [nu, 1, 0],
    [0, 0, (1-nu)/2]], plane strain [[lam+2mu, lam, 0], [lam, lam+2mu, 0], [0, 0, mu]])."""
    if plane not in PLANES:
        raise SceneError("plane", plane, PLANES)
    return Material(E=E, nu=nu, plane=plane).D()


def _mass_form(rho: float) -> BilinearForm:
    """m(u, v) = rho u . v."""

    @BilinearForm
    def form(u, v, w):
        return rho * (u[0] * v[0] + u[1] * v[1])

    return form


# ---- discretisation -----------------------------------------------------------------------
def _discretise(L: float, H: float, E: float, nu: float, rho: float, plane: str, n_thick: int,
                element: str) -> dict[str, Any]:
    """Mesh, basis, K, M (N, N), free dofs (nf,), the tip probe row (N,) of u_y at (L, 0), h."""
    if element not in _ELEMENTS:
        raise SceneError("element", element, DYNAMICS_ELEMENTS)
    n_thick = _check_count("n_thick", n_thick)
    nx = max(1, round(n_thick * L / H))
    mesh = MeshTri.init_tensor(np.linspace(0.0, L, nx + 1), np.linspace(-0.5 * H, 0.5 * H, n_thick + 1))
    basis = Basis(mesh, ElementVector(_ELEMENTS[element]()))
    if not np.array_equal(basis.split_indices()[1], np.arange(1, basis.N, 2)):
        raise RuntimeError("skfem's vector dof numbering is not interleaved")
    K = asm(_elasticity_form(plate_D(E, nu, plane)), basis).tocsr()  # the static solver's form
    M = asm(_mass_form(rho), basis).tocsr()
    clamped = np.abs(basis.doflocs[0]) <= 1e-12 * L  # every component of every dof on x = 0
    free = np.flatnonzero(~clamped)
    probe = basis.probes(np.array([[L], [0.0]])).tocsr()  # rows: u_x, u_y at the point
    tip = np.asarray(probe[1].todense()).ravel()
    return {"mesh": mesh, "basis": basis, "K": K, "M": M, "free": free, "tip": tip,
            "comp": np.arange(basis.N) % 2, "h": max(L / nx, H / n_thick), "nx": nx}


def _lowest_modes(K: sp.csr_matrix, M: sp.csr_matrix, free: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The k lowest (omega^2, phi) of K phi = omega^2 M phi on the free dofs; phi (nf, k), ascending."""
    Kf = K[free][:, free]
    Mf = M[free][:, free]
    if k >= Kf.shape[0] - 1:
        raise SceneError("n_modes", k, f"an integer below {Kf.shape[0] - 1} (the free dofs - 1) on this mesh")
    lam, phi = eigsh(Kf.tocsc(), k=k, M=Mf.tocsc(), sigma=0.0, which="LM")
    order = np.argsort(lam)
    lam, phi = lam[order], phi[:, order]
    if not np.all(np.isfinite(lam)) or lam[0] <= 0.0:
        raise SolveError(f"fem: cantilever eigenproblem gave a non-positive eigenvalue {lam[0]:.3e}")
    return lam, phi


# ---- public API ---------------------------------------------------------------------------
def thin_plate_period(L: float = 0.2, H: float = 0.02, E: float = 2e6, nu: float = 0.3975,
                      rho: float = 1000.0, plane: str = "strain") -> float:
    """First period (s) of the Euler-Bernoulli clamped-free beam, T_1 = 2 pi / omega_1.

    omega_1 = (k_1 L)^2 sqrt(E' I / (rho A L^4)), k_1 L = 1.8751041, I = H^3/12, A = H (unit
    thickness), E' = E/(1-nu^2) for plane strain, E for plane stress. Default data, plane
    strain: T_1 = 0.2540 s.
    """
    L, H, E, nu, rho = _check_material(L, H, E, nu, rho, plane)
    Ep = E / (1.0 - nu**2) if plane == "strain" else E
    omega = EB_K1L**2 * math.sqrt(Ep * (H**3 / 12.0) / (rho * H * L**4))
    return 2.0 * math.pi / omega


def first_mode_shape(x: np.ndarray | float, L: float = 0.2) -> np.ndarray:
    """Euler-Bernoulli clamped-free first mode f(x) / f(L), same shape as ``x``.

    f(x) = cos kx - cosh kx - s (sin kx - sinh kx), s = (cos kL + cosh kL) / (sin kL + sinh kL),
    kL = 1.8751041; f(0) = f'(0) = 0 (clamped), f''(L) = f'''(L) = 0 (free), result 1 at x = L.
    """
    L = _check_positive("L", L)
    k = EB_K1L / L
    s = (math.cos(EB_K1L) + math.cosh(EB_K1L)) / (math.sin(EB_K1L) + math.sinh(EB_K1L))

    def f(z):
        return np.cos(k * z) - np.cosh(k * z) - s * (np.sin(k * z) - np.sinh(k * z))

    return np.asarray(f(np.asarray(x, float)) / f(L))


def crossing_period(t: np.ndarray, y: np.ndarray) -> float:
    """Period of an oscillation y(t) (both (n,)) from its zero crossings.

    Crossings are located by linear interpolation between samples (an upward one where
    y_i <= 0 < y_{i+1}, a downward one where y_i >= 0 > y_{i+1}), so they alternate in
    direction; each full period is the time between alternate crossings c_{k+2} - c_k (same
    direction), and the result is their mean. With exactly two crossings the period is
    2 (c_1 - c_0); with fewer it is nan.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"crossing_period: t and y must be 1D of the same shape, got {t.shape} and {y.shape}")
    a, b = y[:-1], y[1:]
    i = np.flatnonzero(((a <= 0) & (b > 0)) | ((a >= 0) & (b < 0)))
    c = t[i] + (t[i + 1] - t[i]) * (-a[i] / (b[i] - a[i]))
    if len(c) < 2:
        return float("nan")
    if len(c) == 2:
        return float(2.0 * (c[1] - c[0]))
    return float(np.mean(c[2:] - c[:-2]))


def cantilever_modes(L: float = 0.2, H: float = 0.02, E: float = 2e6, nu: float = 0.3975, rho: float = 1000.0,
                     plane: str = "strain", n_thick: int = 8, element: str = "P2",
                     n_modes: int = 3) -> dict[str, Any]:
    """Lowest free-vibration modes of the clamped plate (module doc): K phi = omega^2 M phi.

    Returns a dict with
    ``omega`` (n_modes,) rad/s ascending, ``frequency`` = omega / (2 pi) Hz, ``period`` = 1 / f s;
    ``mode_tip_uy`` (n_modes,): u_y of each mode at the tip centre (L, 0), with the mode scaled so
    that its largest |u_y| over the dofs is 1 and that entry is +1 (for the first bending mode the
    tip value is 1 - 1e-5: the corners of the free end move a little more than its centre);
    ``mode_kind`` (n_modes,) "bending" where the mass-weighted u_y part of the mode exceeds its u_x
    part, else "axial". With L/H = 10 the first two modes are bending modes; the third bending mode
    and the first axial mode (period 4 L / sqrt(E'/rho)) are nearly degenerate (0.01643 s vs
    0.01642 s in plane strain) and mix on the unsymmetric triangle mesh, so mode 3 is either;
    ``n_dof`` the free unknowns (size of the eigenproblem), ``mesh_h`` the largest cell side,
    ``n_elements``, ``nx`` (cells along the length), ``n_thick``.
    """
    L, H, E, nu, rho = _check_material(L, H, E, nu, rho, plane)
    n_modes = _check_count("n_modes", n_modes)
    d = _discretise(L, H, E, nu, rho, plane, n_thick, element)
    free, comp = d["free"], d["comp"]
    lam, phi_f = _lowest_modes(d["K"], d["M"], free, n_modes)
    phi = np.zeros((d["basis"].N, n_modes))
    phi[free] = phi_f
    uy = phi[comp == 1]
    peak = uy[np.argmax(np.abs(uy), axis=0), np.arange(n_modes)]
    phi /= peak
    px, py = phi * (comp == 0)[:, None], phi * (comp == 1)[:, None]  # M does not couple u_x and u_y
    ex = np.einsum("im,im->m", px, d["M"] @ px)
    ey = np.einsum("im,im->m", py, d["M"] @ py)
    omega = np.sqrt(lam)
    frequency = omega / (2.0 * np.pi)
    return {
        "omega": omega,
        "frequency": frequency,
        "period": 1.0 / frequency,
        "mode_tip_uy": d["tip"] @ phi,
        "mode_kind": np.where(ey > ex, "bending", "axial"),
        "n_dof": int(len(free)),
        "mesh_h": float(d["h"]),
        "n_elements": int(d["mesh"].t.shape[1]),
        "nx": int(d["nx"]),
        "n_thick": int(n_thick),
    }


def cantilever_transient(vy0: Callable[[np.ndarray], np.ndarray], t_end: float, dt: float | None = None,
                         L: float = 0.2, H: float = 0.02, E: float = 2e6, nu: float = 0.3975, rho: float = 1000.0,
                         plane: str = "strain", n_thick: int = 8, element: str = "P2",
                         n_samples: int = 400,
                         body_force: Callable[[np.ndarray], np.ndarray | None] | None = None) -> dict[str, Any]:
    """Vibration of the clamped plate from u = 0, v = (0, vy0(x)), average-acceleration Newmark.

    ``body_force(x (m, 2)) -> (m, 2) | None``: a load per unit volume (the run context's sum of the
    declared effects' body forces, gravity), integrated as F = int b . v at the cell quadrature
    points; M a + K u = F, so a_0 = M^-1 F, every step's right-hand side gains F, and ``energy`` is
    the balance 1/2 v^T M v + 1/2 u^T K u - F . u (the same as before without a load).

    ``vy0`` maps points (n, 2) to y-velocities (n,); it is interpolated at the u_y dofs (zero on
    the clamped edge). Time step: the given ``dt`` as it is (Newmark's average acceleration is
    unconditionally stable; its period error grows as (omega dt)^2 / 12), or T_1 / 200 with T_1 the
    first modal period on the same mesh; the run takes n_steps = ceil(t_end / dt) steps and ends at
    n_steps dt >= t_end (as the fixed-step Verlet loop does). Sampling is the recorder's business:
    ``n_samples`` times spread over the steps (every step when there are fewer), never the step. Newmark (beta = 1/4, gamma = 1/2), K_eff = K + M / (beta dt^2)
    factored once (SuperLU, minimum-degree ordering of K_eff + K_eff^T), per step
    K_eff u_{n+1} = M (u_n / (beta dt^2) + v_n / (beta dt) + (1/(2 beta) - 1) a_n),
    a_{n+1} = (u_{n+1} - u_n) / (beta dt^2) - v_n / (beta dt) - (1/(2 beta) - 1) a_n,
    v_{n+1} = v_n + dt ((1 - gamma) a_n + gamma a_{n+1}).

    Returns a dict with ``t`` (n_samples,) s (step times, as evenly spread as the steps allow,
    first 0, last t_end), ``tip_uy`` (n_samples,) u_y at (L, 0), ``energy`` (n_samples,) kinetic +
    strain energy 1/2 v^T M v + 1/2 u^T K u (J per unit thickness), ``energy_drift``
    max |E - E_0| / E_0 over the samples, ``period_from_crossings`` (s; ``crossing_period`` of the
    tip history at every time step, nan with fewer than two crossings), ``period_modal`` T_1,
    ``dt``, ``n_steps``, ``n_dof`` (free unknowns).
    """
    L, H, E, nu, rho = _check_material(L, H, E, nu, rho, plane)
    t_end = _check_positive("t_end", t_end)
    n_samples = _check_count("n_samples", n_samples, low=2)
    if dt is not None:
        dt = _check_positive("dt", dt)
    if not callable(vy0):
        raise SceneError("vy0", vy0, "a callable mapping points (n, 2) to y-velocities (n,)")
    d = _discretise(L, H, E, nu, rho, plane, n_thick, element)
    K, M, free, comp, basis = d["K"], d["M"], d["free"], d["comp"], d["basis"]
    lam, _ = _lowest_modes(K, M, free, 1)
    period_modal = float(2.0 * np.pi / np.sqrt(lam[0]))
    if dt is None:
        dt = period_modal / 200.0
    n_steps = max(1, math.ceil(t_end / dt - 1e-9))
    n_samples = min(n_samples, n_steps + 1)

    ydofs = np.flatnonzero(comp == 1)
    vals = np.asarray(vy0(basis.doflocs[:, ydofs].T.copy()), float)
    if vals.shape != (len(ydofs),):
        raise SceneError("vy0", getattr(vy0, "__name__", repr(vy0)),
                         "a callable returning shape (n,) for points (n, 2)",
                         f"returned shape {vals.shape} for {len(ydofs)} points")
    v = np.zeros(basis.N)
    v[ydofs] = vals
    Kf = K[free][:, free].tocsc()
    Mf = M[free][:, free].tocsc()
    tip = d["tip"][free]
    u = np.zeros(len(free))
    v = v[free]
    F = np.zeros(len(free))
    b = None
    if body_force is not None:
        xq = np.asarray(basis.global_coordinates())  # (2, nel, nq)
        b = body_force(xq.reshape(2, -1).T)
    if b is not None:
        F = _load(basis, np.asarray(b, float).T.reshape((2, *xq.shape[1:])))[free]
    a = splu(Mf, permc_spec="MMD_AT_PLUS_A").solve(F) if F.any() else np.zeros(len(free))  # M a_0 = F - K u_0
    c0 = 1.0 / (NEWMARK_BETA * dt**2)
    c1 = 1.0 / (NEWMARK_BETA * dt)
    c2 = 1.0 / (2.0 * NEWMARK_BETA) - 1.0
    lu = splu((Kf + c0 * Mf).tocsc(), permc_spec="MMD_AT_PLUS_A")  # symmetric: less fill than COLAMD

    take = np.floor(np.linspace(0.0, n_steps, n_samples) + 0.5).astype(np.int64)
    is_sample = np.zeros(n_steps + 1, bool)
    is_sample[take] = True
    tip_all = np.zeros(n_steps + 1)
    energy = []

    def total_energy(u: np.ndarray, v: np.ndarray) -> float:
        e = float(0.5 * v @ (Mf @ v) + 0.5 * u @ (Kf @ u))
        return e - float(F @ u) if b is not None else e

    energy.append(total_energy(u, v))
    for n in range(1, n_steps + 1):
        u_new = lu.solve(Mf @ (c0 * u + c1 * v + c2 * a) + F) if b is not None else \
            lu.solve(Mf @ (c0 * u + c1 * v + c2 * a))
        a_new = c0 * (u_new - u) - c1 * v - c2 * a
        v = v + dt * ((1.0 - NEWMARK_GAMMA) * a + NEWMARK_GAMMA * a_new)
        u, a = u_new, a_new
        tip_all[n] = tip @ u
        if is_sample[n]:
            energy.append(total_energy(u, v))
    if not np.all(np.isfinite(tip_all)):
        raise SolveError("fem: the Newmark transient produced non-finite values")
    t_all = dt * np.arange(n_steps + 1)
    energy = np.asarray(energy)
    e0 = energy[0]
    drift = float(np.max(np.abs(energy - e0)) / e0) if e0 > 0 else 0.0
    u_full = np.zeros(basis.N)
    u_full[free] = u
    v_full = np.zeros(basis.N)
    v_full[free] = v
    nv = mesh_vertices = d["mesh"].p.shape[1]
    return {
        "t": t_all[take],
        "tip_uy": tip_all[take],
        "vertices": d["mesh"].p.T.copy(),
        "u_vertices": u_full[: 2 * nv].reshape(nv, 2) if _vertex_dofs_first(basis, nv) else None,
        "v_vertices": v_full[: 2 * nv].reshape(nv, 2) if _vertex_dofs_first(basis, nv) else None,
        "mesh_vertices": mesh_vertices,
        "energy": energy,
        "energy_drift": drift,
        "period_from_crossings": crossing_period(t_all, tip_all),
        "period_modal": period_modal,
        "dt": float(dt),
        "t_end": float(t_all[-1]),
        "n_steps": int(n_steps),
        "n_dof": int(len(free)),
    }


def _vertex_dofs_first(basis: Basis, n_vertices: int) -> bool:
    """True when the first 2 n_vertices dofs are (u_x, u_y) at the mesh vertices, in order."""
    loc = basis.doflocs[:, : 2 * n_vertices : 2]
    return bool(np.allclose(loc, basis.mesh.p))
