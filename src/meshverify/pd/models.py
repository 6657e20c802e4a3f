"""Peridynamic material models: bond-based PMB and the linear peridynamic solid (LPS).

Bond-based prototype microelastic brittle material (PMB; Silling 2000, Silling & Askari 2005)::

    s = (|xi + eta| - |xi|) / |xi|,   f_ij = c G_ij s M_ij,   M = (xi + eta) / |xi + eta|,
    rho u''_i = sum_j f_ij beta_ij V_j + b_i,   W_i = 1/4 sum_j c G_ij s^2 |xi| beta_ij V_j.

Micromodulus c (DESIGN.md): 1D 2E/(A delta^2); plane stress 9E/(pi t delta^3) (nu = 1/3);
plane strain 48E/(5 pi t delta^3) (nu = 1/4); 3D 18K/(pi delta^4) (nu = 1/4, K = E / (3 (1 - 2 nu))).
Bond-based PD fixes Poisson's ratio.

LPS in 2D (Silling, Epton, Weckner, Xu & Askari 2007; the plane version of Le, Silling, Bond &
Mitchell 2014), constant influence function, extension e = |xi + eta| - |xi|::

    m_i = sum_j |xi|^2 w_ij,   theta_i = (2 / m_i) sum_j |xi| e_ij w_ij,   e^d = e - theta |xi| / 2,
    W_i = k'/2 theta_i^2 + alpha_i/2 sum_j w_ij (e^d_ij)^2,   alpha_i = 8 mu / m_i * a_fix,
    t_ij = (2 k' / m_i) theta_i |xi| + alpha_i e^d_ij,   rho u''_i = sum_j (t_ij + t_ji) M_ij w_ij + b_i,

with w_ij = G_ij beta_ij V_j, the 2D bulk modulus k' = lambda' + mu (plane strain lambda + mu,
plane stress E / (2 (1 - nu))), and a_fix = m / (2 dev_a) the factor that makes the discrete
interior stencil reproduce mu exactly for deviatoric strains along the lattice axes, diag(1, -1)
(dev_a = sum |xi|^2 (n_x^2 - n_y^2)^2 w; at m = 3 the lattice is cubic, not isotropic: the pure
shear [[0, 1], [1, 0]] is then 3.7 % soft). On a square lattice theta is exact for any uniform
strain, so k' needs no factor.

LPS in 3D (Silling et al. 2007, constant influence function)::

    m_i = sum_j |xi|^2 w_ij,   theta_i = (3 / m_i) sum_j |xi| e_ij w_ij,   e^d = e - theta |xi| / 3,
    W_i = K/2 theta_i^2 + alpha_i/2 sum_j w_ij (e^d_ij)^2,   alpha_i = 15 mu / m_i * a_fix,
    t_ij = (3 K / m_i) theta_i |xi| + alpha_i e^d_ij,

with a_fix = 4 m / (15 dev_a) (dev_a = sum |xi|^2 (n_x^2 - n_y^2)^2 w of the interior family: the
deviatoric strain diag(1, -1, 0) then has the continuum energy 2 mu exactly); theta is exact for any
uniform strain on a cubic lattice (sum w xi xi^T = m/3 I by symmetry).

Model objects. A model is a subclass of ``PDModel`` that owns its parameters (built from the
[method] table, the material and the lattice by ``build``) and answers everything a solver asks:
``forces(x, u, state) -> (f, w)`` (nonlinear, through the compiled bond loops of
``meshverify.pd.compiled``, one source for 2 and 3 components, breaking compiled in only when the
state carries the fracture effect's flags), ``stiffness`` (the linearised K of the static solve),
``critical_dt`` (stable explicit step), ``critical_stretch`` (breaking), and the output fields it
adds. ``pd/solvers.py`` has no branch on the model or the dimension. The built-in models live in
``pd/pmb.py`` (``BondBased``, "bond") and ``pd/lps.py`` (``LPS``, "lps"); a later model (e.g. the
non-ordinary state-based correspondence model, Silling et al. 2007 sec. 15, with the shape tensor
K_i = sum_j w_ij xi xi^T of ``solvers.nonlocal_gradient``) is one module ``pd/correspondence.py``
with one subclass and one line ``register_model(Correspondence)``, plus its module name in
``_BUILTIN``; the ``method.model`` choices, the error messages and the tests read the registry.

Kernel arrays (``compiled``): x, u (n, 2) or (n, 3) float64 (1D models pad y = 0), CSR bonds
``indptr`` (n + 1,), ``indices`` (nb,) int32; per-bond coefficients (nb,). The bond length |xi| is
recomputed from x in every kernel (it is cheaper than reading it: the step is memory-bound), and the
extension is computed as e = (2 xi.eta + eta.eta) / (|xi + eta| + |xi|), free of the cancellation of
|xi + eta| - |xi| at small strains (so a static relaxation converges below a relative residual of
1e-8 at strain 1e-7). Particle order: spatially coherent (a random permutation of the same lattice
makes the PMB kernel 2.3 times slower at 1e7 bonds).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib import import_module
from typing import Any, ClassVar, Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import SceneError
from .bonds import BondFamily, build_bonds
from .compiled import NO_FLAGS, lps_dilatation_kernel, lps_force_kernel, pmb_kernel

__all__ = ["PDMaterial", "PDModel", "Lattice", "ForceState", "Breaking", "register_model", "available_models",
           "get_model", "stiffness_matrix", "extension_operator", "interior_stencil",
           "pmb_forces", "pmb_forces_breaking", "pmb_forces_3d", "lps_dilatation", "lps_dilatation_breaking",
           "lps_forces"]


@dataclass(frozen=True)
class PDMaterial:
    """Elastic constants of a PD model in ``dim`` 1 | 2 | 3 with horizon ``delta``.

    ``thickness``: t of a 2D model (volumes are t dx^2); ``area``: A of a 1D bar (volumes A dx).
    """

    dim: int
    delta: float
    E: float
    nu: float
    plane: str = "stress"
    rho: float = 1.0
    thickness: float = 1.0
    area: float = 1.0

    @classmethod
    def of(cls, dim: int, delta: float, material, area: float = 1.0) -> PDMaterial:
        """From a meshverify Material (E, nu, plane, rho, thickness)."""
        return cls(dim, delta, material.E, material.nu, material.plane, material.rho, material.thickness, area)

    @property
    def mu(self) -> float:
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def lam2d(self) -> float:
        """Effective 2D lambda': plane stress E nu/(1 - nu^2), plane strain E nu/((1 + nu)(1 - 2 nu))."""
        if self.plane == "strain":
            return self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        return self.E * self.nu / (1.0 - self.nu**2)

    @property
    def bulk2d(self) -> float:
        """k' = lambda' + mu, so that W = k'/2 (tr eps)^2 + mu eps^d : eps^d."""
        return self.lam2d + self.mu

    @property
    def lam3d(self) -> float:
        """Lame's lambda = E nu / ((1 + nu)(1 - 2 nu)) (3D)."""
        return self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))

    @property
    def bulk3d(self) -> float:
        """Bulk modulus K = E / (3 (1 - 2 nu)), W = K/2 (tr eps)^2 + mu eps^d : eps^d (3D)."""
        return self.E / (3.0 * (1.0 - 2.0 * self.nu))

    @property
    def bulk(self) -> float:
        """The bulk modulus of the model's dimension: k' in 2D, K in 3D."""
        return self.bulk3d if self.dim == 3 else self.bulk2d

    @property
    def c11(self) -> float:
        """Modulus of a uniaxial strain, W = 1/2 c11 eps^2: E in 1D, lambda' + 2 mu in 2D, lambda + 2 mu in 3D."""
        if self.dim == 3:
            return self.lam3d + 2.0 * self.mu
        return self.E if self.dim == 1 else self.lam2d + 2.0 * self.mu

    @property
    def micromodulus(self) -> float:
        """c of the PMB model (module docstring)."""
        d = self.delta
        if self.dim == 1:
            return 2.0 * self.E / (self.area * d**2)
        if self.dim == 3:
            return 18.0 * self.bulk3d / (math.pi * d**4)
        if self.plane == "stress":
            return 9.0 * self.E / (math.pi * self.thickness * d**3)
        return 48.0 * self.E / (5.0 * math.pi * self.thickness * d**3)

    @property
    def cell_factor(self) -> float:
        """Physical volume per unit lattice volume: A (1D), t (2D) or 1 (3D)."""
        if self.dim == 3:
            return 1.0
        return self.area if self.dim == 1 else self.thickness

    def critical_stretch(self, G0: float) -> float:
        """s0 from the fracture energy G0 = (energy of the bonds across a unit crack area).

        2D: G0 = c t s0^2 delta^4 / 4, so plane stress (c = 9E/(pi t delta^3)) s0 = sqrt(4 pi G0 / (9 E delta))
        (Silling & Askari 2005; Ha & Bobaru 2010) and plane strain (c = 48E/(5 pi t delta^3))
        s0 = sqrt(5 pi G0 / (12 E delta)); 1D s0 = sqrt(3 G0 / (E delta)) (G0 = c s0^2 delta^3 A / 6);
        3D G0 = pi c s0^2 delta^5 / 10 with c = 18K/(pi delta^4): s0 = sqrt(5 G0 / (9 K delta)) (DESIGN.md).
        """
        if self.dim == 3:
            return math.sqrt(5.0 * G0 / (9.0 * self.bulk3d * self.delta))
        if self.dim == 1:
            return math.sqrt(3.0 * G0 / (self.E * self.delta))
        if self.plane == "strain":
            return math.sqrt(5.0 * math.pi * G0 / (12.0 * self.E * self.delta))
        return math.sqrt(4.0 * math.pi * G0 / (9.0 * self.E * self.delta))


# ---- what a model is built from and what a force evaluation carries ---------------------------
@dataclass(frozen=True)
class Lattice:
    """What a model's parameters are computed from: particles ``x`` (n, dim) at lattice spacing ``dx``,
    the bond family (after the pre-cracks), the [method] options, the pre-cracks and the image
    ghosts (``image`` (n,): the body particle a ghost mirrors, -1 otherwise; None without ghosts)."""

    x: np.ndarray
    dx: float
    bonds: BondFamily
    options: dict
    cracks: list = field(default_factory=list)
    image: np.ndarray | None = None


class Breaking(Protocol):
    """The fracture effect's flags as the kernels read them (``solvers.Fracture``): critical stretch
    ``s0``, ``intact`` (nb,) uint8 (set to 0 for ever when a bond breaks), ``breakable`` (n,) uint8."""

    s0: float
    intact: np.ndarray
    breakable: np.ndarray


@dataclass
class ForceState:
    """What a force evaluation reads besides x and u, and where it writes: CSR bonds (``indices``
    int32 below 2^31 particles), the breaking flags (None: the kernels without a stretch test run),
    the force density ``f`` (n, d), the energy density ``w`` (n,) and the model's work arrays."""

    indptr: np.ndarray
    indices: np.ndarray
    breaking: Breaking | None
    f: np.ndarray
    w: np.ndarray
    work: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def of(cls, bonds: BondFamily, dim: int, breaking: Breaking | None = None) -> ForceState:
        n = bonds.n_particles
        indices = bonds.indices.astype(np.int32) if n < 2**31 else bonds.indices
        return cls(bonds.indptr, indices, breaking, np.zeros((n, dim)), np.zeros(n))

    @property
    def flags(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(intact, breakable, s0) for the kernels; placeholders without breaking."""
        b = self.breaking
        return (NO_FLAGS, NO_FLAGS, 0.0) if b is None else (b.intact, b.breakable, float(b.s0))


# ---- the model interface and its registry -------------------------------------------------------
class PDModel(ABC):
    """A peridynamic material model: its parameters and every answer a solver needs from it.

    Class attributes: ``name`` (the ``method.model`` value), ``label`` (for messages), ``description``
    (the option's help), ``dimensions`` (1, 2, 3 it is implemented in), ``static_fracture`` (whether
    its stiffness is a sum of independent bonds, so sequentially linear breaking applies).
    ``params``: the model's arrays and constants by name (``params["model"]`` is the name).
    """

    name: ClassVar[str]
    label: ClassVar[str]
    description: ClassVar[str] = ""
    dimensions: ClassVar[frozenset[int]] = frozenset({2, 3})
    static_fracture: ClassVar[bool] = False

    def __init__(self, params: dict[str, Any], note: str = ""):
        self.params = params
        self.note = note

    # -- building --
    @classmethod
    def check(cls, material: PDMaterial) -> None:
        """SceneError when the model cannot represent ``material`` (its dimension here; subclasses add)."""
        if material.dim not in cls.dimensions:
            others = [f'"{name}"' for name, m in available_models().items() if material.dim in m.dimensions]
            dims = " and ".join(f"{d}D" for d in sorted(cls.dimensions))
            raise SceneError("method.model", cls.name, f"{' | '.join(others)} for {material.dim}D problems "
                             f"({cls.label} is implemented in {dims})", f"is not available in {material.dim}D")

    @classmethod
    @abstractmethod
    def build(cls, material: PDMaterial, lattice: Lattice) -> PDModel:
        """The model with its parameters for this material and lattice."""

    # -- nonlinear forces --
    def new_state(self, bonds: BondFamily, dim: int, breaking: Breaking | None = None) -> ForceState:
        """Work arrays of ``forces`` for kernel dimension ``dim`` (2 or 3)."""
        return ForceState.of(bonds, dim, breaking)

    @abstractmethod
    def forces(self, x: np.ndarray, u: np.ndarray, state: ForceState) -> tuple[np.ndarray, np.ndarray]:
        """Force density f (n, d) and strain energy density w (n,) at displacement u (n, d), d = 2 | 3
        (x, u C-contiguous); with ``state.breaking`` bonds past s0 break first. Returns state.f, state.w."""

    def fields(self, state: ForceState) -> dict[str, np.ndarray]:
        """Output fields (n,) of the last ``forces`` evaluation (LPS: the dilatation)."""
        return {}

    # -- linearised --
    @abstractmethod
    def stiffness(self, x: np.ndarray, bonds: BondFamily, volume: np.ndarray,
                  intact: np.ndarray | None = None) -> sp.csr_matrix:
        """Linearised stiffness K (n dim, n dim), forces V_i f_i = -K u for small u; ``intact``: mask
        (nb,) of the bonds still there (default all)."""

    def linear_fields(self, x: np.ndarray, bonds: BondFamily, u: np.ndarray) -> dict[str, np.ndarray]:
        """Output fields (n,) of a static (linearised) solution u (n, ncomp)."""
        return {}

    def bond_stiffness(self, bonds: BondFamily, volume: np.ndarray) -> np.ndarray | None:
        """k_b (nb,) with K = sum over undirected bonds k_b e_b e_b^T, or None when the stiffness is not a
        sum of independent bonds (state-based models: no sequentially linear breaking)."""
        return None

    # -- time step and breaking --
    def critical_dt(self, x: np.ndarray, bonds: BondFamily, volume: np.ndarray, mass: np.ndarray,
                    ncomp: int) -> float:
        """2 / omega_max with omega_max^2 the largest eigenvalue of M^-1 K (Lanczos, fixed start vector so
        every run gets the same step; the Gershgorin bound if Lanczos does not converge)."""
        K = self.stiffness(x, bonds, volume)
        d = 1.0 / np.sqrt(np.repeat(mass, ncomp))
        A = sp.diags(d) @ K @ sp.diags(d)
        try:
            v0 = np.cos(np.arange(A.shape[0]) * 0.7)
            lam = float(spla.eigsh(A, k=1, which="LA", tol=1e-8, v0=v0, return_eigenvectors=False)[0])
        except spla.ArpackNoConvergence:
            lam = float(np.max(np.abs(A).sum(axis=1)))
        return 2.0 / np.sqrt(lam)

    def step_bound(self, bonds: BondFamily, rho: float) -> tuple[str, float] | None:
        """A closed-form stable-step bound of the model (name, value), noted next to ``critical_dt``."""
        return None

    def critical_stretch(self, material: PDMaterial, G0: float) -> float:
        """s0 from the fracture energy G0 (the bond-based relation of ``PDMaterial.critical_stretch``)."""
        return material.critical_stretch(G0)


_MODELS: dict[str, type[PDModel]] = {}
#: modules of the models that ship with meshverify (each registers its class on import)
_BUILTIN = ("meshverify.pd.pmb", "meshverify.pd.lps")


def register_model(cls: type[PDModel]) -> type[PDModel]:
    """Make ``cls`` available as ``method.model = cls.name`` (usable as a class decorator); a class
    that leaves an abstract method (build, forces, stiffness) unimplemented is refused here, at
    registration, not at the first run that needs it."""
    missing = sorted(getattr(cls, "__abstractmethods__", ()))
    if missing:
        raise TypeError(f"peridynamic model {getattr(cls, 'name', cls.__name__)!r} does not implement "
                        f"{', '.join(missing)} (abstract in PDModel)")
    _MODELS[cls.name] = cls
    return cls


def available_models() -> dict[str, type[PDModel]]:
    """Registered models by name: the built-ins in ``_BUILTIN`` order, then the others as registered."""
    for module in _BUILTIN:
        import_module(module)

    def rank(name: str) -> int:
        module = _MODELS[name].__module__
        return _BUILTIN.index(module) if module in _BUILTIN else len(_BUILTIN)

    return {name: _MODELS[name] for name in sorted(_MODELS, key=rank)}


def get_model(name: str) -> type[PDModel]:
    models = available_models()
    if name not in models:
        raise SceneError("method.model", name, sorted(models), "is an unknown peridynamic model")
    return models[name]


def model_of(params: dict[str, Any]) -> PDModel:
    """The model object whose ``params`` these are (``params["model"]`` names its class)."""
    return get_model(params["model"])(params)


# ---- linear operators --------------------------------------------------------------------------
def extension_operator(x: np.ndarray, bonds: BondFamily, intact: np.ndarray | None = None) -> sp.csr_matrix:
    """E (nb, n dim): linearised extension e_b = n_b . (u_j - u_i) of every directed bond, dofs
    interleaved (dof = particle * dim + component); rows of broken bonds (``intact`` == 0) zero."""
    n, dim = x.shape
    i, j = bonds.owner, bonds.indices
    nvec = bonds.direction(x)
    rows = np.repeat(np.arange(bonds.n_bonds), 2 * dim)
    cols = np.column_stack([j[:, None] * dim + np.arange(dim), i[:, None] * dim + np.arange(dim)]).ravel()
    vals = np.column_stack([nvec, -nvec]).ravel()
    E = sp.csr_matrix((vals, (rows, cols)), shape=(bonds.n_bonds, n * dim))
    return E if intact is None else sp.diags(np.asarray(intact, float)) @ E


def stiffness_matrix(x: np.ndarray, bonds: BondFamily, params: dict, volume: np.ndarray,
                     intact: np.ndarray | None = None) -> sp.csr_matrix:
    """Linearised PD stiffness K (n dim, n dim) of the model whose parameters are ``params``
    (``PDSystem.params``): the function form of ``PDModel.stiffness``."""
    return model_of(params).stiffness(x, bonds, volume, intact)


def interior_stencil(dx: float, delta: float, volume_correction: str = "exact", dim: int = 2) -> dict[str, float]:
    """Moments of the family of a particle with a full horizon on the lattice (unit cell volume
    dx^dim, dim 2 or 3): m = sum |xi|^2 w, the bond-based uniaxial moment sum n_x^4 |xi| w, the
    cross moment sum n_x^2 n_y^2 |xi| w (the bond-based C_1122 / C_1111 of the stencil is cross / uniaxial, its
    Poisson's ratio), the isotropic moment sum |xi| w (3D: the PMB energy of eps = e I is c e^2 / 4 sum |xi| w) and the
    deviatoric moments sum |xi|^2 (n.A n)^2 w of A = diag(1, -1) and A = [[0, 1], [1, 0]] (in the
    x-y plane)."""
    k = int(math.ceil(delta / dx)) + 1
    g = np.arange(-k, k + 1) * dx
    grids = np.meshgrid(*([g] * dim), indexing="ij")
    pts = np.column_stack([c.ravel() for c in grids])
    centre = int(np.argmin(np.linalg.norm(pts, axis=1)))
    bonds = build_bonds(pts, dx, delta, volume_correction)
    sl = slice(bonds.indptr[centre], bonds.indptr[centre + 1])
    xi = pts[bonds.indices[sl]] - pts[centre]
    r, w = bonds.length[sl], bonds.volume[sl]
    nx, ny = xi[:, 0] / r, xi[:, 1] / r
    return {"m": float(np.sum(r * r * w)), "uniaxial": float(np.sum(nx**4 * r * w)),
            "cross": float(np.sum(nx * nx * ny * ny * r * w)), "isotropic": float(np.sum(r * w)),
            "dev_a": float(np.sum(r * r * (nx * nx - ny * ny) ** 2 * w)),
            "dev_b": float(np.sum(r * r * (2 * nx * ny) ** 2 * w))}


# ---- function forms of the compiled loops, any dimension (x.shape[1] = 2 or 3) --------------------
def pmb_forces(x, u, indptr, indices, coef, f, w) -> None:
    """PMB force density f (n, d) and energy density w (n,), no breaking (``compiled.pmb_kernel``)."""
    pmb_kernel(x.shape[1], False)(x, u, indptr, indices, coef, f, w, NO_FLAGS, NO_FLAGS, 0.0)


def pmb_forces_breaking(x, u, indptr, indices, coef, f, w, intact, breakable, s0) -> None:
    """As ``pmb_forces``, after breaking every intact bond with s > s0 (both ends breakable)."""
    pmb_kernel(x.shape[1], True)(x, u, indptr, indices, coef, f, w, intact, breakable, s0)


#: the former name of the 3D PMB kernel (``pmb_forces`` takes any dimension)
pmb_forces_3d = pmb_forces


def lps_dilatation(x, u, indptr, indices, wvol, inv_m, theta) -> None:
    """LPS dilatation theta (n,), no breaking (``compiled.lps_dilatation_kernel``)."""
    lps_dilatation_kernel(x.shape[1], False)(x, u, indptr, indices, wvol, inv_m, theta, NO_FLAGS, NO_FLAGS, 0.0)


def lps_dilatation_breaking(x, u, indptr, indices, wvol, inv_m, theta, intact, breakable, s0) -> None:
    """theta of the intact bonds, after breaking every intact bond with s > s0 (both ends breakable)."""
    lps_dilatation_kernel(x.shape[1], True)(x, u, indptr, indices, wvol, inv_m, theta, intact, breakable, s0)


def lps_forces(x, u, indptr, indices, wvol, A, B, theta, f, w, intact=None) -> None:
    """LPS force density f (n, d) and deviatoric energy density w (n,) (``compiled.lps_force_kernel``);
    ``intact`` (nb,) uint8: skip the broken bonds."""
    lps_force_kernel(x.shape[1], intact is not None)(x, u, indptr, indices, wvol, A, B, theta,
                                                     NO_FLAGS if intact is None else intact, f, w)
