"""Peridynamic systems and their solvers: static sparse solve, explicit dynamics, sequentially
linear fracture.

Boundary conditions (Madenci & Oterkus 2014, 4.4; Peridigm's fictitious layers):

- a Dirichlet part (or a "velocity" part of a dynamic run) gets a layer of particles of thickness
  delta *outside* the body whose listed components are prescribed, u = g(x) at the layer particle
  (the problem's function evaluated there, so an exact field continues into the layer); the other
  components of the layer are free material;
- a Neumann part with a non-zero traction t gets a load layer [L, L + delta] outside the body that
  carries the body force b = t / d (d = layer volume per unit length of the part), so the body
  itself keeps its size and the whole load passes its boundary (spreading it over the last delta
  inside the body would cost -delta / (2L) against F L / (E A)); ``method.load_layer = "row"`` makes
  that layer one particle row (thickness dx) instead: the layer is fictitious material whose stress
  falls from t to 0 across it, and its disturbance of the body near the loaded edge is most of the
  plate-in-tension error (with the exact displacement held there instead it is a twentieth or less);
  one row halves the nodal error at every spacing but concentrates the disturbance on the particles
  next to the loaded edge, whose own error (and so a quantity measured there) grows
  (tests/test_pd.py, studies/pd_plate_floor.py);
- a traction-free part has no layer (the surface correction handles it).

The material model (``system.model``, a ``models.PDModel``: bond-based PMB or LPS, any dimension)
answers every model question: nonlinear forces, linearised stiffness, stable step, critical stretch,
output fields; nothing here branches on the model or the dimension.

Static: K_ff u_f = f_f - K_fp g_p with the linearised stiffness (``PDModel.stiffness``),
solved directly; a problem without Dirichlet parts is solved with three Lagrange multipliers
(zero mean translation and rotation; one in 1D). Explicit: the shared velocity Verlet integrator
(``meshverify.dynamics``) with the nonlinear PMB / LPS forces, the stable step
dt_crit = 2 / sqrt(lambda_max(M^-1 K)) (Lanczos on the assembled stiffness; the bond-based bound of
Silling & Askari 2005, sqrt(2 rho / sum_j V_j c / |xi|), is noted next to it).

Sequentially linear fracture (static scenes with the fracture effect; Rots & Invernizzi 2004 for
the idea, here for bonds): solve at the problem's load; the bond that reaches s0 first breaks at
the load factor lambda_b = s0 / s_b; remove it (and its ties), re-solve, repeat. The recorded loads
are the saw-tooth of a load-controlled test: the first entry is the load at which the first bond
breaks, the largest one the failure load. Re-solves use the Woodbury identity on the intact
factorisation (K = K0 - U C U^T, one back-substitution per broken bond).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..dynamics import Constraint, Forces
from ..errors import SolveError
from ..geometry import Segment
from ..geometry import as_xy as _xy
from ..particles import ParticleSet, make_particles
from .bonds import BondFamily, build_bonds
from .models import Lattice, PDMaterial, PDModel, available_models, get_model

# re-exported (explicit ``as``): the breaking loops' function forms stay reachable here; the models call
# the compiled variants themselves, and only a state with the fracture effect's flags selects them
from .models import lps_dilatation_breaking as lps_dilatation_breaking
from .models import pmb_forces_breaking as pmb_forces_breaking

__all__ = ["PDSystem", "build_system", "static_solve", "adr_solve", "ADRResult", "ExplicitPD", "Fracture",
           "sequential_fracture", "nonlocal_gradient"]


@dataclass
class PDSystem:
    """Everything a PD solve needs: particles (all, body and layers), bonds, the material model with
    its parameters, prescribed components and loads. Shapes: ``x`` (n, dim); ``prescribed`` (n, ncomp)
    bool with values ``g`` (n, ncomp); ``body_force`` (n, ncomp) per unit volume; ``volume`` (n,) physical."""

    particles: ParticleSet
    bonds: BondFamily
    material: PDMaterial
    model: PDModel
    volume: np.ndarray
    prescribed: np.ndarray
    g: np.ndarray
    body_force: np.ndarray
    velocity_parts: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: image ghosts of static Dirichlet layers: body particle mirrored onto each layer particle
    #: (-1: none), and u_ghost = sign * u_image + shift per component, shapes (n,), (n, ncomp) x 2
    image: np.ndarray | None = None
    image_sign: np.ndarray | None = None
    image_shift: np.ndarray | None = None

    @property
    def x(self) -> np.ndarray:
        return self.particles.x

    @property
    def params(self) -> dict:
        """The model's parameters by name (``params["model"]`` is its name)."""
        return self.model.params

    @property
    def dim(self) -> int:
        return self.particles.dim

    @property
    def has_dirichlet(self) -> bool:
        return bool(self.prescribed.any())

    def padded(self, a: np.ndarray) -> np.ndarray:
        """(n, 1) -> (n, 2) with zeros (the 1D model runs the 2D kernels); (n, 2), (n, 3) unchanged."""
        return np.ascontiguousarray(a if a.shape[1] >= 2 else np.column_stack([a[:, 0], np.zeros(len(a))]))

    def breakable(self) -> np.ndarray:
        """Particles whose bonds may break: the body (layers are boundary devices), (n,) uint8."""
        return self.particles.body.astype(np.uint8)


def _traction_is_zero(bc, domain) -> bool:
    pts, normals, _ = domain.boundary_quadrature(bc.part, domain.min_extent / 8, order=2)
    return bool(np.all(np.asarray(bc.value(pts, normals)) == 0.0))


def _project(curve, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on ``curve`` and its outward normals there (counter-clockwise loop)."""
    t = curve.parameter(pts)
    tan = curve.tangent(t)
    tan = tan / np.linalg.norm(tan, axis=1)[:, None]
    return curve.point(t), np.column_stack([tan[:, 1], -tan[:, 0]])


def build_system(problem, spacing: float, opts: dict, dynamic: bool = False, phase=None) -> PDSystem:
    """Particles, bonds and model parameters of ``problem`` at lattice spacing ``spacing``.

    opts: the [method] table (model, horizon_ratio, volume_correction, surface_correction).
    ``dynamic``: use the problem's dynamic_conditions() instead of boundary_conditions().
    ``phase``: the run's phase timer (``RunContext.phase``), for "nodes" and "neighbors".
    """
    phase = phase or (lambda name: contextlib.nullcontext())
    dx = float(spacing)
    delta = float(opts["horizon_ratio"]) * dx
    conditions = problem.dynamic_conditions() if dynamic else problem.boundary_conditions()
    domain = problem.domain
    loaded = [bc for bc in conditions if bc.kind == "neumann" and not _traction_is_zero(bc, domain)]
    held = [bc for bc in conditions if bc.kind in ("dirichlet", "velocity")]
    layers = {bc.part: delta for bc in held}
    load_depth = dx if opts.get("load_layer", "horizon") == "row" else delta
    layers.update({bc.part: load_depth for bc in loaded if bc.part not in layers})
    with phase("nodes"):
        particles = make_particles(problem, dx, layers)
    notes: list[str] = []
    ncomp = problem.n_components
    use_images = not dynamic and opts.get("dirichlet", "image") == "image"
    image = image_sign = image_shift = None
    if use_images:
        dirichlet = [bc for bc in held if bc.kind == "dirichlet"]
        particles, image, image_sign, image_shift = _add_images(particles, dirichlet, domain, ncomp, delta, notes)
    x = particles.x
    n, dim = x.shape
    model_class = get_model(opts["model"])
    mat = PDMaterial.of(dim, delta, problem.material, float(problem.cross_section_area()))
    model_class.check(mat)
    cracks = problem.precracks()
    with phase("neighbors"):
        bonds = build_bonds(x, dx, delta, opts["volume_correction"], cracks)
    prescribed = np.zeros((n, ncomp), bool)
    g = np.zeros((n, ncomp))
    velocity_parts = []
    for bc in held:
        mask = particles.layers[bc.part]
        comps = list(bc.components) if bc.components is not None else list(range(ncomp))
        if bc.kind == "dirichlet":
            vals = np.asarray(bc.value(_xy(x[mask])), float).reshape(int(mask.sum()), ncomp)
            for c_ in comps:
                prescribed[mask, c_] = True
                g[mask, c_] = vals[:, c_]
        else:
            for c_ in comps:
                prescribed[mask, c_] = True
            velocity_parts.append((mask, comps, bc.value))
    body_force = np.zeros((n, ncomp))
    for bc in loaded:
        mask = particles.layers[bc.part]
        curve = domain.parts[bc.part]
        if dim == 1:
            depth = mask.sum() * dx
            normal = np.tile([1.0 if bc.part == "right" else -1.0, 0.0], (int(mask.sum()), 1))
            pts = _xy(x[mask])
        elif dim == 3:  # a face: the part's length times the z extent
            z0, z1 = problem.z_extent
            depth = mask.sum() * dx**3 / (curve.length * (z1 - z0))
            p2, n2 = _project(curve, x[mask][:, :2])
            pts = np.column_stack([p2, x[mask][:, 2]])
            normal = np.column_stack([n2, np.zeros(len(n2))])
        else:
            depth = mask.sum() * dx * dx / curve.length
            pts, normal = _project(curve, x[mask])
            if not isinstance(curve, Segment):
                notes.append(f"load layer on curved part {bc.part!r}: depth averaged over its length")
        t = np.asarray(bc.value(pts, normal), float).reshape(int(mask.sum()), ncomp)
        body_force[mask] += t / depth
    volume = np.full(n, dx**dim * mat.cell_factor)
    model = model_class.build(mat, Lattice(x, dx, bonds, opts, cracks, image))
    notes.append(model.note)
    return PDSystem(particles, bonds, mat, model, volume, prescribed, g, body_force, velocity_parts, notes,
                    image, image_sign, image_shift)


def _add_images(particles: ParticleSet, dirichlet: list, domain, ncomp: int, delta: float, notes: list[str]):
    """Image ghosts of the Dirichlet parts that are axis-aligned segments (method of images,
    Prudhomme & Diehl 2020): every particle within delta of the part's line on the body side (body,
    load layers, other ghosts) is mirrored across it; a prescribed component is odd about the
    boundary value, u(x_g) = 2 g(x_b) - u(x'), a free one even, u(x_g) = u(x') (a symmetry plane).
    Mirror points that are not particles yet (corners, the ends of load layers) are added.
    Returns the extended particle set and image (n,), sign (n, ncomp), shift (n, ncomp)."""
    from scipy.spatial import cKDTree

    dx, dim = particles.spacing, particles.dim
    x = particles.x.copy()
    n0 = len(x)
    body = particles.body.copy()
    lines = []
    for bc in dirichlet:
        curve = domain.parts[bc.part]
        comps = list(bc.components) if bc.components is not None else list(range(ncomp))
        if not isinstance(curve, Segment):
            notes.append(f"Dirichlet part {bc.part!r} is curved: its layer is held at the prescribed values")
            continue
        p0, p1 = np.asarray(curve.p0, float), np.asarray(curve.p1, float)
        if dim == 1 or abs(p0[0] - p1[0]) < 1e-12 * dx:
            axis, c = 0, p0[0]
        elif abs(p0[1] - p1[1]) < 1e-12 * dx and dim in (2, 3):
            axis, c = 1, p0[1]
        else:
            notes.append(f"Dirichlet part {bc.part!r} is not axis-aligned: its layer is held at the prescribed values")
            continue
        side = np.sign(np.mean(x[body, axis]) - c)
        lines.append((bc, axis, c, side, comps))
    image = -np.ones(n0, np.int64)
    sign = np.ones((n0, ncomp))
    shift = np.zeros((n0, ncomp))
    is_layer = np.zeros(n0, bool)
    for bc in dirichlet:
        is_layer |= particles.layers[bc.part]
    for _ in range(2):
        for bc, axis, c, side, comps in lines:
            d = side * (x[:, axis] - c)
            src = np.nonzero((d > 0) & (d <= delta + 1e-9 * dx))[0]
            q = x[src].copy()
            q[:, axis] = 2 * c - q[:, axis]
            foot = _xy(q).copy()
            foot[:, axis] = c
            gb = np.asarray(bc.value(foot), float).reshape(len(src), ncomp)
            s_part = np.ones((len(src), ncomp))
            h_part = np.zeros((len(src), ncomp))
            for comp in comps:
                s_part[:, comp] = -1.0
                h_part[:, comp] = 2.0 * gb[:, comp]
            base = np.where(image[src] >= 0, image[src], src)
            s_new = s_part * np.where(image[src, None] >= 0, sign[src], 1.0)
            h_new = s_part * np.where(image[src, None] >= 0, shift[src], 0.0) + h_part
            dist, k = cKDTree(x).query(q)
            hit = dist < 1e-6 * dx
            assign = hit & is_layer[np.where(hit, k, 0)] & (image[np.where(hit, k, 0)] < 0)
            kk = k[assign]
            image[kk], sign[kk], shift[kk] = base[assign], s_new[assign], h_new[assign]
            add = ~hit
            if add.any():
                x = np.vstack([x, q[add]])
                image = np.concatenate([image, base[add]])
                sign = np.vstack([sign, s_new[add]])
                shift = np.vstack([shift, h_new[add]])
                is_layer = np.concatenate([is_layer, np.zeros(int(add.sum()), bool)])
                body = np.concatenate([body, np.zeros(int(add.sum()), bool)])
    for _ in range(4):  # a ghost whose image became a ghost later: compose the two reflections
        chain = np.nonzero(image >= 0)[0]
        chain = chain[image[image[chain]] >= 0]
        if not len(chain):
            break
        mid = image[chain]
        shift[chain] = sign[chain] * shift[mid] + shift[chain]
        sign[chain] = sign[chain] * sign[mid]
        image[chain] = image[mid]
    n = len(x)
    extra = n - n0
    layers = {p: np.concatenate([m, np.zeros(extra, bool)]) for p, m in particles.layers.items()}
    ps = ParticleSet(x=np.ascontiguousarray(x), volume=np.full(n, particles.volume[0]), spacing=dx, dim=dim,
                     body=body, layers=layers, depth=particles.depth)
    if extra:
        notes.append(f"{extra} image ghosts added at corners and load-layer ends")
    return ps, (image if (image >= 0).any() else None), sign, shift


# ---- static ------------------------------------------------------------------------------------
def _rigid_modes(x: np.ndarray, ncomp: int) -> np.ndarray:
    n = len(x)
    if ncomp == 1:
        return np.ones((n, 1))
    if ncomp == 3:  # three translations, three rotations w x (x - x_c)
        R = np.zeros((n * 3, 6))
        xc = x - x.mean(axis=0)
        for a in range(3):
            R[a::3, a] = 1.0
        for k, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
            R[a::3, 3 + k] = -xc[:, b]
            R[b::3, 3 + k] = xc[:, a]
        return R
    R = np.zeros((n * 2, 3))
    R[0::2, 0] = 1.0
    R[1::2, 1] = 1.0
    xc = x - x.mean(axis=0)
    R[0::2, 2] = -xc[:, 1]
    R[1::2, 2] = xc[:, 0]
    return R


def reduction(system: PDSystem) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """u = T a + g0 over all dofs (n ncomp,): the unknowns ``a`` are the free components of particles
    that are not image ghosts; ghosts follow their image, prescribed components are g. Returns T
    (n ncomp, nf), g0 (n ncomp,) and the dofs of the unknowns (nf,) (whose equations are solved)."""
    n, ncomp = system.prescribed.shape
    P = system.prescribed.copy()
    g0 = np.where(P, system.g, 0.0)
    ghost = np.zeros(n, bool) if system.image is None else system.image >= 0
    own = ~P & ~ghost[:, None]
    own_dofs = np.nonzero(own.ravel())[0]
    col_of = -np.ones(n * ncomp, np.int64)
    col_of[own_dofs] = np.arange(len(own_dofs))
    rows = [own_dofs]
    cols = [np.arange(len(own_dofs))]
    vals = [np.ones(len(own_dofs))]
    if ghost.any():
        gi = np.nonzero(ghost)[0]
        for c in range(ncomp):
            img = system.image[gi]
            col = col_of[img * ncomp + c]
            fixed = P[img, c]  # the image's component is itself prescribed: the ghost follows its value
            chained = (col < 0) & ~fixed
            if chained.any():
                k = int(gi[np.flatnonzero(chained)[0]])
                raise SolveError(
                    f"peridynamics: the mirror image of layer particle {k} at {system.x[k].round(6).tolist()} is "
                    "itself a layer particle (the body is too thin for its Dirichlet layer at this spacing): use a "
                    "smaller nodes.spacing")
            free_img = col >= 0
            rows.append(gi[free_img] * ncomp + c)
            cols.append(col[free_img])
            vals.append(system.image_sign[gi[free_img], c])
            g0[gi, c] = system.image_shift[gi, c] + np.where(fixed, system.image_sign[gi, c] * system.g[img, c], 0.0)
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n * ncomp, len(own_dofs)))
    return T, g0.ravel(), own_dofs


class _StaticOperator:
    """The reduced operator A = (K T)[dofs] (plus Lagrange rows for a free body), factorised once:
    ``solve(rhs)`` -> a. Non-symmetric when image ghosts are present (SuperLU in symmetric mode)."""

    def __init__(self, K: sp.csr_matrix, T: sp.csr_matrix, dofs: np.ndarray, x: np.ndarray, ncomp: int,
                 augment: bool):
        A = sp.csr_matrix(K @ T)[dofs]
        self.nf = A.shape[0]
        if augment:
            R = _rigid_modes(x, ncomp)[dofs]
            R = R / np.linalg.norm(R, axis=0)
            A = sp.bmat([[A, sp.csr_matrix(R)], [sp.csr_matrix(R.T), None]], format="csc")
        try:  # structurally almost symmetric: order A^T + A, keep the diagonal pivots (SuperLU symmetric mode)
            self.lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise SolveError(f"the peridynamic stiffness is singular ({exc}): a part of the body is not held "
                             "(check the boundary conditions and pre-cracks)") from None
        self.size = A.shape[0]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        full = np.zeros((self.size,) + rhs.shape[1:])
        full[: self.nf] = rhs
        return self.lu.solve(full)[: self.nf]


def _static_parts(system: PDSystem, K: sp.csr_matrix):
    x, ncomp = system.x, system.prescribed.shape[1]
    T, g0, dofs = reduction(system)
    f = (system.body_force * system.volume[:, None]).ravel()
    op = _StaticOperator(K, T, dofs, x, ncomp, augment=not system.has_dirichlet)
    rhs = (f - K @ g0)[dofs]
    return op, T, g0, dofs, rhs


def static_solve(system: PDSystem, intact: np.ndarray | None = None) -> tuple[np.ndarray, sp.csr_matrix]:
    """Displacements (n, ncomp) of all particles and the stiffness used."""
    K = system.model.stiffness(system.x, system.bonds, system.volume, intact)
    op, T, g0, dofs, rhs = _static_parts(system, K)
    u = T @ op.solve(rhs) + g0
    return u.reshape(-1, system.prescribed.shape[1]), K


@dataclass
class ADRResult:
    """Outcome of ``adr_solve``: displacements (n, ncomp) of all particles, iterations, the final
    relative residual ||R|| / ||R_0||, whether it reached the tolerance, and the last damping c."""

    u: np.ndarray
    iterations: int
    residual: float
    converged: bool
    damping: float


def adr_solve(system: PDSystem, tol: float = 1e-8, max_iter: int = 200_000) -> ADRResult:
    """Adaptive dynamic relaxation (Kilic & Madenci 2010) with the nonlinear PD forces.

    Unknowns a (nf,): the free components of the non-ghost particles, u = T a + g0 (``reduction``);
    residual R(a) = (f_int(u) + f_ext)[dofs] (n ncomp rows of ``ExplicitPD.forces``, dofs only).
    Fictitious diagonal density from the Gershgorin bound of the reduced stiffness A = (K T)[dofs],
    lambda_ii = 1/4 dt^2 sum_j |A_ij| with dt = 1, so that central differences are stable
    (omega_max dt <= 2). Central-difference iterations with adaptive damping::

        v^{1/2} = dt R^0 / (2 lambda),
        v^{n+1/2} = ((2 - c^n dt) v^{n-1/2} + 2 dt R^n / lambda) / (2 + c^n dt),   a^{n+1} = a^n + dt v^{n+1/2},
        c^n = 2 sqrt(a^T K_loc a / a^T a),   K_loc,ii = -(R_i^n - R_i^{n-1}) / (lambda_ii dt v_i^{n-1/2}),

    (c = 0 when the quotient is negative, capped below 2 / dt), until ||R^n|| <= tol ||R^0||.
    Without a Dirichlet part the body has rigid modes and ADR would drift: SolveError.
    """
    if not system.has_dirichlet:
        raise SolveError("adaptive dynamic relaxation needs a Dirichlet part (a free body has rigid modes); "
                         "use method.solver = 'direct'")
    ncomp = system.prescribed.shape[1]
    K = system.model.stiffness(system.x, system.bonds, system.volume)
    T, g0, dofs = reduction(system)
    A = sp.csr_matrix(K @ T)[dofs]
    lam = 0.25 * np.asarray(abs(A).sum(axis=1)).ravel()
    if not np.all(lam > 0):
        raise SolveError(f"adaptive dynamic relaxation: {int(np.sum(lam <= 0))} unknowns have no stiffness "
                         "(a particle without bonds)")
    model = ExplicitPD(system)
    n = len(system.x)

    def residual(a: np.ndarray) -> np.ndarray:
        u = (T @ a + g0).reshape(n, ncomp)
        f = model.forces(u, u, 0.0, 1.0)
        total = f.internal + (f.external if f.external is not None else 0.0)
        return total.ravel()[dofs]

    a = np.zeros(len(dofs))
    R = residual(a)
    r0 = float(np.linalg.norm(R))
    if r0 == 0.0:
        return ADRResult((T @ a + g0).reshape(n, ncomp), 0, 0.0, True, 0.0)
    v = 0.5 * R / lam
    a += v
    c = 0.0
    rel = 1.0
    it = 1
    while it < max_iter:
        R_new = residual(a)
        rel = float(np.linalg.norm(R_new)) / r0
        if rel <= tol:
            break
        moving = np.abs(v) > 0.0
        kloc = np.zeros_like(a)
        kloc[moving] = -(R_new[moving] - R[moving]) / (lam[moving] * v[moving])
        num, den = float(np.dot(a * kloc, a)), float(np.dot(a, a))
        c = min(2.0 * np.sqrt(num / den), 1.999) if num > 0.0 and den > 0.0 else 0.0
        v = ((2.0 - c) * v + 2.0 * R_new / lam) / (2.0 + c)
        a += v
        R = R_new
        it += 1
        if not np.isfinite(rel):
            raise SolveError(f"adaptive dynamic relaxation diverged at iteration {it}")
    return ADRResult((T @ a + g0).reshape(n, ncomp), it, rel, rel <= tol, c)


def nonlocal_gradient(x: np.ndarray, bonds: BondFamily, u: np.ndarray) -> np.ndarray:
    """grad u_i = (sum_j w_ij (u_j - u_i) xi^T) K_i^-1, K_i = sum_j w_ij xi xi^T (the LPS shape tensor
    gradient, exact for linear fields on a full or symmetric family). Returns (n, ncomp, 2)."""
    n, dim = x.shape
    i, j, w = bonds.owner, bonds.indices, bonds.volume
    xi = x[j] - x[i]
    du = u[j] - u[i]
    Kt = np.zeros((n, dim, dim))
    Nt = np.zeros((n, u.shape[1], dim))
    for a in range(dim):
        for b in range(dim):
            Kt[:, a, b] = np.bincount(i, w * xi[:, a] * xi[:, b], minlength=n)
        for c in range(u.shape[1]):
            Nt[:, c, a] = np.bincount(i, w * du[:, c] * xi[:, a], minlength=n)
    grad = np.einsum("nca,nab->ncb", Nt, np.linalg.inv(Kt))
    if dim == 1:
        grad = np.concatenate([grad, np.zeros((n, u.shape[1], 1))], axis=2)
    return grad


# ---- explicit --------------------------------------------------------------------------------
@dataclass
class Fracture:
    """The fracture effect's state: critical stretch, intact flags (nb,) uint8 (never set back),
    which particles may break, and the initial bond counts for the damage."""

    s0: float
    intact: np.ndarray
    breakable: np.ndarray
    initial: np.ndarray

    @classmethod
    def of(cls, system: PDSystem, params: dict) -> Fracture:
        s0 = params["s0"] if params.get("s0") is not None else \
            system.model.critical_stretch(system.material, params["G0"])
        return cls(float(s0), np.ones(system.bonds.n_bonds, np.uint8), system.breakable(),
                   system.bonds.counts().astype(float))

    def damage(self, bonds: BondFamily) -> np.ndarray:
        """phi_i = 1 - intact bonds / initial bonds, in [0, 1], shape (n,)."""
        kept = np.add.reduceat(self.intact.astype(float), bonds.indptr[:-1]) if bonds.n_bonds else 0.0
        kept = np.where(self.initial > 0, kept, 0.0)
        return np.where(self.initial > 0, 1.0 - kept / np.maximum(self.initial, 1.0), 0.0)


class ExplicitPD:
    """The PD model for ``meshverify.dynamics.integrate``: masses (n,), nonlinear forces, stable step.
    The 1D bar runs the 2D kernels (x, u padded with y = 0); 2D and 3D run their own."""

    def __init__(self, system: PDSystem, fracture: Fracture | None = None):
        self.system = system
        self.fracture = fracture
        self.model = system.model
        self.x2 = system.padded(system.x)
        self.state = self.model.new_state(system.bonds, self.x2.shape[1], fracture)
        self.mass = system.material.rho * system.volume
        self.external = system.body_force * system.volume[:, None]
        self._dt_crit: float | None = None

    def forces(self, u: np.ndarray, v: np.ndarray, t: float, dt: float) -> Forces:
        s = self.system
        f, w = self.model.forces(self.x2, s.padded(u), self.state)
        internal = s.volume[:, None] * f[:, :s.dim]
        return Forces(internal=internal, external=self.external if self.external.any() else None,
                      strain_energy=float(np.dot(s.volume, w)))

    def fields(self) -> dict[str, np.ndarray]:
        """The model's fields of the last force evaluation (LPS: ``dilatation``), (n,) each."""
        return self.model.fields(self.state)

    def critical_dt(self) -> float:
        """2 / omega_max with omega_max^2 the largest eigenvalue of M^-1 K (``PDModel.critical_dt``)."""
        if self._dt_crit is None:
            s = self.system
            self._dt_crit = self.model.critical_dt(s.x, s.bonds, s.volume, self.mass, s.prescribed.shape[1])
        return self._dt_crit

    def step_bound(self) -> tuple[str, float] | None:
        """The model's closed-form step bound (bond-based: Silling & Askari 2005), or None."""
        return self.model.step_bound(self.system.bonds, self.system.material.rho)


def constraints_of(system: PDSystem, model: ExplicitPD) -> tuple[Constraint, ...]:
    """Prescribed velocities of the layers of the "velocity" parts (and held Dirichlet layers)."""
    out = []
    ncomp = system.prescribed.shape[1]
    for mask, comps, value in system.velocity_parts:
        m = np.zeros((len(system.x), ncomp), bool)
        m[np.ix_(mask, comps)] = True
        count = int(mask.sum())

        def velocity(t, value=value, comps=comps, count=count):
            v = np.asarray(value(t), float)
            if v.ndim == 0:
                return float(v)
            return np.broadcast_to(v[list(comps)] if v.size == ncomp else v, (count, len(comps))).ravel()

        out.append(Constraint(m, velocity))
    held = system.prescribed.copy()
    for c in out:
        held &= ~c.mask
    if held.any():
        out.append(Constraint(held, lambda t: 0.0))
    return tuple(out)


# ---- sequentially linear fracture ----------------------------------------------------------------
@dataclass
class FractureHistory:
    """One entry per break event: load factor, number of broken (undirected) bonds, extent of the
    broken zone (min and max x of the broken bonds' midpoints)."""

    load_factor: list[float] = field(default_factory=list)
    broken: list[int] = field(default_factory=list)
    x_min: list[float] = field(default_factory=list)
    x_max: list[float] = field(default_factory=list)


def sequential_fracture(system: PDSystem, fracture: Fracture, stop: Callable[[FractureHistory], bool],
                        max_events: int = 5000, tie: float = 1e-6) -> tuple[np.ndarray, FractureHistory]:
    """Sequentially linear bond breaking (module docstring) of a static system whose model is a sum of
    independent bonds (``PDModel.bond_stiffness``; bond-based).

    Returns the displacements at the last load factor (n, ncomp) and the history. ``stop(history)``
    ends the run (e.g. when the broken zone reaches a given length); ``tie``: bonds whose load factor
    is within this relative distance of the smallest break in the same event (symmetric twins).
    """
    x, bonds, ncomp = system.x, system.bonds, system.prescribed.shape[1]
    k_bond = system.model.bond_stiffness(bonds, system.volume)  # K = sum_undirected k e e^T
    if k_bond is None:
        able = " | ".join(repr(name) for name, m in available_models().items() if m.static_fracture)
        raise SolveError("static fracture (sequentially linear bond breaking) is implemented for "
                         f"method.model = {able}; use effects.dynamics for {system.model.label} fracture")
    K = system.model.stiffness(x, bonds, system.volume)
    op, T, g0, dofs, rhs = _static_parts(system, K)
    u0 = op.solve(rhs)
    dof_index = -np.ones(K.shape[0], np.int64)
    dof_index[dofs] = np.arange(len(dofs))
    i_all, j_all = bonds.owner, bonds.indices
    upper = np.nonzero((i_all < j_all) & fracture.breakable[i_all].astype(bool)
                       & fracture.breakable[j_all].astype(bool))[0]
    # position of the twin j->i of every bond i->j
    key = i_all.astype(np.int64) * len(x) + j_all
    twin_key = j_all.astype(np.int64) * len(x) + i_all
    order = np.argsort(key)
    twin = order[np.searchsorted(key[order], twin_key)]
    nvec = bonds.direction(x)
    mid = 0.5 * (x[i_all] + x[j_all])

    nf = len(dofs)
    width = 2 * ncomp

    def bond_vector(b) -> tuple[np.ndarray, np.ndarray]:
        """U_b as (free dof indices, values) with e_b = U_b . u_f (prescribed dofs dropped: index 0, value 0)."""
        idx, val = np.zeros(width, np.int64), np.zeros(width)
        k = 0
        for node, sign in ((j_all[b], 1.0), (i_all[b], -1.0)):
            for c in range(ncomp):
                d = dof_index[node * ncomp + c]
                if d >= 0:
                    idx[k], val[k] = d, sign * nvec[b, c]
                k += 1
        return idx, val

    cap = 64
    Z = np.zeros((nf, cap), order="F")  # K0^-1 U_b, one column per broken bond
    U_idx = np.zeros((cap, width), np.int64)
    U_val = np.zeros((cap, width))
    S = np.zeros((cap, cap))  # C^-1 - U^T Z
    Sinv = np.zeros((0, 0))
    k = 0
    Utu0 = np.zeros(cap)
    hist = FractureHistory()
    broken_mask = np.zeros(bonds.n_bonds, bool)
    uf = u0
    for _ in range(max_events):
        u = (T @ uf + g0).reshape(-1, ncomp)
        ext = np.einsum("bc,bc->b", nvec[upper], u[j_all[upper]] - u[i_all[upper]])
        s = ext / bonds.length[upper]
        s[broken_mask[upper]] = 0.0
        pos = s > 0
        if not pos.any():
            break
        lam = np.full(len(s), np.inf)
        lam[pos] = fracture.s0 / s[pos]
        lam_min = float(lam.min())
        new = upper[lam <= lam_min * (1.0 + tie)]
        if k + len(new) > cap:
            cap = max(2 * cap, k + len(new))
            Z = np.asfortranarray(np.hstack([Z, np.zeros((nf, cap - Z.shape[1]))]))
            U_idx = np.vstack([U_idx, np.zeros((cap - len(U_idx), width), np.int64)])
            U_val = np.vstack([U_val, np.zeros((cap - len(U_val), width))])
            S2 = np.zeros((cap, cap))
            S2[:k, :k] = S[:k, :k]
            S = S2
            Utu0 = np.concatenate([Utu0, np.zeros(cap - len(Utu0))])
        k0 = k
        for b in new:
            broken_mask[b] = broken_mask[twin[b]] = True
            fracture.intact[b] = fracture.intact[twin[b]] = 0
            U_idx[k], U_val[k] = bond_vector(b)
            rhs = np.zeros(nf)
            np.add.at(rhs, U_idx[k], U_val[k])
            Z[:, k] = op.solve(rhs)
            Utu0[k] = U_val[k] @ u0[U_idx[k]]
            k += 1
        # new entries of U^T Z (K T is not symmetric with image ghosts): new columns, then new rows
        S[:k, k0:k] = -np.einsum("aw,awb->ab", U_val[:k], Z[U_idx[:k], k0:k])
        S[k0:k, :k0] = -np.einsum("aw,awb->ab", U_val[k0:k], Z[U_idx[k0:k], :k0])
        S[np.arange(k0, k), np.arange(k0, k)] += 1.0 / k_bond[new]
        # bordered inverse of S (Schur complement of the new block), O(k^2) per event
        Bm, Cm, Dm = S[:k0, k0:k], S[k0:k, :k0], S[k0:k, k0:k]
        AiB, CAi = Sinv @ Bm, Cm @ Sinv
        try:
            Sc = np.linalg.inv(Dm - Cm @ AiB)
        except np.linalg.LinAlgError:
            raise SolveError("sequentially linear fracture: the body separated (singular stiffness after "
                             f"{k} broken bonds)") from None
        Sinv = np.block([[Sinv + AiB @ Sc @ CAi, -AiB @ Sc], [-Sc @ CAi, Sc]])
        hist.load_factor.append(lam_min)
        nb = int(broken_mask[upper].sum())
        hist.broken.append(nb)
        bm = mid[upper[broken_mask[upper]]]
        hist.x_min.append(float(bm[:, 0].min()))
        hist.x_max.append(float(bm[:, 0].max()))
        if stop(hist):
            break
        # Woodbury: (K0 - U C U^T)^-1 r = K0^-1 r + Z (C^-1 - U^T Z)^-1 U^T K0^-1 r
        uf = u0 + Z[:, :k] @ (Sinv @ Utu0[:k])
        if not np.all(np.isfinite(uf)) or np.max(np.abs(uf)) > 1e6 * max(np.max(np.abs(u0)), 1e-300):
            break
    u = (T @ uf + g0).reshape(-1, ncomp)
    return u * (hist.load_factor[-1] if hist.load_factor else 1.0), hist
