"""What a problem is: domain, material, loads, boundary parts, exact fields, expected rates; and
the registry through which every problem is found by name.

A problem class holds its parameters (overridable from the scene's [problem] table) and the
default material; an instance is built for one scene and answers every question a method, the
FEM reference, the norms and the report ask. Exact solutions live here and nowhere else.

Conventions: points ``x`` have shape (n, 2); scalar problems (Poisson, -div(grad u) = f) have
``n_components = 1``; elasticity (-div sigma = b) has 2. Fields return (n, ncomp); gradients
(n, ncomp, 2) with ``[:, i, j] = d u_i / d x_j``.

This module is the neutral layer between the problem library (``meshverify.problems``, one
module per problem) and everything that works with problems without being one: methods, the FEM
reference, the norms, the run context. It imports no problem; the registry's look-ups
(``available``, ``get_problem_class``, ``make_problem``) load the library on first use, as the
method and effect registries load theirs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import import_module
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .errors import MeshverifyError, SceneError
from .geometry import Domain
from .material import Material
from .schema import Option

if TYPE_CHECKING:
    from .solution import Solution

__all__ = ["BoundaryCondition", "Quantity", "Problem", "REGISTRY", "register_problem", "available",
           "get_problem_class", "make_problem"]


@dataclass(frozen=True)
class BoundaryCondition:
    """Data on one boundary part.

    ``kind = "dirichlet"``: ``value(x)`` -> (n, ncomp) prescribed u; only ``components`` are fixed
    (None = all; a roller fixes one). ``kind = "neumann"``: ``value(x, normal)`` -> (n, ncomp),
    the traction sigma.n (elasticity) or flux grad(u).n (Poisson). ``kind = "velocity"`` (explicit
    dynamics): ``value(t)`` -> prescribed velocity of the part's components at time t, a scalar or
    (ncomp,); particle methods impose it on the layer of particles across the part.
    """

    part: str
    kind: str
    value: Callable[..., np.ndarray]
    components: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("dirichlet", "neumann", "velocity"):
            raise ValueError(f"boundary condition kind {self.kind!r}")


@dataclass(frozen=True)
class Quantity:
    """A quantity of interest: ``evaluate(solution)`` -> float, compared with ``reference``."""

    name: str
    #: the reference value, or None for a quantity reported by its value only
    reference: float | None
    evaluate: Callable[[Solution], float]
    description: str = ""
    source: str = ""
    #: effects the quantity needs (a period needs dynamics); it is measured only when all of them
    #: are declared and every other declared effect leaves the physics as it is (a numerical device,
    #: ``Effect.physical = False``, such as artificial viscosity) or is listed in ``tolerates``
    requires: tuple[str, ...] = ()
    tolerates: tuple[str, ...] = ()

    def applies(self, effects: set[str] | frozenset[str]) -> bool:
        """True when this quantity means something for a run with the declared ``effects``."""
        from .effects import EFFECTS

        others = set(effects) - set(self.requires) - set(self.tolerates)
        return set(self.requires) <= set(effects) and not any(EFFECTS[e].physical for e in others if e in EFFECTS)

    def measure(self, solution: Solution) -> dict[str, Any]:
        """{value, reference, rel_error}; a quantity the run cannot measure (``NotMeasurableError``) is
        {value: None, reference, rel_error: None, not_measured: the reason}."""
        from .errors import NotMeasurableError

        reference = None if self.reference is None else float(self.reference)
        try:
            value = float(self.evaluate(solution))
        except NotMeasurableError as exc:
            return {"value": None, "reference": reference, "rel_error": None, "not_measured": str(exc)}
        if reference is None:
            return {"value": value, "reference": None, "rel_error": None}
        rel = abs(value - self.reference) / abs(self.reference) if self.reference else abs(value)
        return {"value": value, "reference": float(self.reference), "rel_error": float(rel)}


#: instance attributes of every problem that a parameter of the same name must not replace (the
#: manufactured problem's ``domain`` parameter is read from ``params``)
_RESERVED = frozenset({"domain", "material", "params", "name", "kind"})


class Problem(ABC):
    """Base class; subclasses set the class attributes and implement the hooks below."""

    #: registry name, used in scene files
    name: ClassVar[str]
    #: one line for `meshverify problems`
    description: ClassVar[str]
    #: "poisson" or "elasticity"
    kind: ClassVar[str]
    #: parameters overridable from [problem]: name -> Option (with default and doc)
    parameters: ClassVar[dict[str, Option]] = {}
    #: material defaults for elasticity problems (keys of Material)
    default_material: ClassVar[dict[str, Any]] = {}
    #: expected convergence rates by polynomial order of the method: {1: {"l2": 2, "h1": 1}, ...}
    expected_rates: ClassVar[dict[int, dict[str, float]]] = {
        1: {"l2": 2.0, "h1": 1.0, "energy": 1.0},
        2: {"l2": 3.0, "h1": 2.0, "energy": 2.0},
    }
    #: True when exact_u / exact_grad are available
    has_exact: ClassVar[bool] = True
    #: True when no Dirichlet condition removes the rigid-body / constant modes
    free_floating: ClassVar[bool] = False
    #: spatial dimension of the particle models (1 for a bar: particles on the x axis of the
    #: domain; the 2D domain is then only for pictures and the spacing check)
    dimension: ClassVar[int] = 2
    #: analyses the problem means something in: "static" (a solve) and/or "explicit" (a run with
    #: effects.dynamics); the loader refuses a scene that asks for another one. Default: static,
    #: and explicit too for elasticity (the dynamic response to the loads from rest)
    analyses: ClassVar[frozenset[str]] = frozenset({"static", "explicit"})
    #: a problem that the shipped scenes pair with one scene per Galerkin method (FEM and RKPM);
    #: False for the dynamic, 1D and 3D problems of the particle methods
    galerkin: ClassVar[bool] = True

    # ---- hooks that some methods read, with their defaults ---------------------------------
    #: period (Lx, Ly) of a periodic box, or None (SPH's tension block)
    periodic_box: ClassVar[tuple[float, float] | None] = None
    #: z extent (z0, z1) of a 3D body extruded from the 2D domain (meshverify.particles)
    z_extent: tuple[float, float] | None = None
    #: x of a symmetry line x = const of a plane problem (u_x = 0 there; the domain is the half on
    #: x >= symmetry_x), or None: every explicit method holds it (RKPM d_x = 0, SPH mirror
    #: particles, FEM u_x = 0), so they all solve the same half
    symmetry_x: float | None = None

    def __init__(self, params: dict[str, Any], material: Material | None):
        self.params = dict(params)
        for name in type(self).parameters:  # declared parameters as attributes: self.L, self.P, ...
            if name in self.params and name not in _RESERVED:
                setattr(self, name, self.params[name])
        self.material = material
        self.domain: Domain = self.build_domain()

    @classmethod
    def resolve_kind(cls, params: dict[str, Any]) -> str:
        """The problem kind for these (validated) parameters; a problem whose kind depends on
        its parameters (``manufactured``) overrides this."""
        return cls.kind

    # ---- convenience -----------------------------------------------------------------------
    @property
    def n_components(self) -> int:
        return 1 if self.kind == "poisson" else 2

    #: True when the problem only makes sense as an explicit run (set from ``analyses``)
    dynamic_only: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.dynamic_only = cls.analyses == frozenset({"explicit"})

    def has_supports(self) -> bool:
        """True when some essential condition (Dirichlet part) holds the body in a static solve."""
        return any(bc.kind == "dirichlet" for bc in self.boundary_conditions())

    def has_traction(self, explicit: bool = False) -> bool:
        """True when a Neumann part carries a non-zero traction (of the explicit run's conditions
        when ``explicit``), sampled at a few boundary points of that part."""
        conditions = self.dynamic_conditions() if explicit else self.boundary_conditions()
        for bc in conditions:
            if bc.kind != "neumann":
                continue
            pts, normals, _ = self.domain.boundary_quadrature(bc.part, self.domain.min_extent / 8, order=2)
            if len(pts) and np.any(np.asarray(bc.value(pts, normals)) != 0.0):
                return True
        return False

    def check_effects(self, effects: dict[str, dict[str, Any]]) -> None:
        """Refuse (SceneError) declared effects whose parameters disagree with the problem's own
        references (a Griffith stress computed from another fracture energy). Default: none."""
        return None

    @property
    def prestress(self) -> float:
        """Uniform initial stress sigma0 (an isotropic prestress, SPH's tension block). Default 0."""
        return 0.0

    def precracks(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Segments ((x0, y0), (x1, y1)) across which no bond exists at t = 0 (PD). Default none."""
        return []

    def fracture_stop(self, history: Any) -> bool:
        """Whether a sequential-fracture history has reached the problem's failure (PD). Default:
        never, so the run goes to its own limit."""
        return False

    def cross_section_area(self) -> float:
        """Cross-section area of a 1D bar (its particles carry volume dx * area). Default 1."""
        return 1.0

    # ---- hooks -----------------------------------------------------------------------------
    @abstractmethod
    def build_domain(self) -> Domain:
        """The problem's domain (built once per instance)."""

    def body_force(self, x: np.ndarray) -> np.ndarray:
        """Source f (Poisson) or body force b (elasticity), (n, ncomp). Default zero."""
        return np.zeros((len(x), self.n_components))

    @abstractmethod
    def boundary_conditions(self) -> list[BoundaryCondition]:
        """Dirichlet and Neumann data, one entry per boundary part that carries data."""

    def exact_u(self, x: np.ndarray) -> np.ndarray:
        """Exact field (n, ncomp); problems without one (``has_exact = False``) say so."""
        raise MeshverifyError(f"problem {self.name!r} has no exact solution")

    def exact_grad(self, x: np.ndarray) -> np.ndarray:
        """Exact gradient (n, ncomp, 2)."""
        raise MeshverifyError(f"problem {self.name!r} has no exact solution")

    def exact_stress(self, x: np.ndarray) -> np.ndarray:
        """Cauchy stress (n, 2, 2) of the exact field (elasticity)."""
        return self.material.stress(self.exact_grad(x))

    def quantities(self) -> list[Quantity]:
        """Quantities of interest with their reference values."""
        return []

    # ---- explicit dynamics (particle methods) ----------------------------------------------
    def initial_velocity(self, x: np.ndarray) -> np.ndarray:
        """Velocity at t = 0, (n, ncomp). Default: at rest."""
        return np.zeros((len(x), self.n_components))

    def dynamic_conditions(self) -> list[BoundaryCondition]:
        """Boundary conditions of an explicit run. Default: each Dirichlet part held at rest (zero
        velocity on its components), Neumann parts as in the static problem."""
        out = []
        for bc in self.boundary_conditions():
            if bc.kind == "dirichlet":
                out.append(BoundaryCondition(bc.part, "velocity", lambda t: 0.0, bc.components))
            else:
                out.append(bc)
        return out

    def body_contains(self, x: np.ndarray) -> np.ndarray:
        """Mask (n,) of the points inside the body; default: the domain. A problem whose body is
        not one simply bounded loop (two rings) overrides it; its domain then bounds the body."""
        return self.domain.contains(x, tol=0.0)

    def initial_displacement(self, x: np.ndarray, spacing: float) -> np.ndarray:
        """Displacement at t = 0 of particles at lattice positions x (n, dim). Default: none."""
        return np.zeros((len(x), self.n_components))

    def probes(self) -> dict[str, tuple[tuple[float, float], int]]:
        """Probes of an explicit run, sampled into the run's history: name -> (point, component) (the
        displacement of the particle nearest to the point, e.g. a cantilever's tip), "rms_deviation"
        (rms displacement about the mean) or a callable f(X, u, v) -> float on the reference
        positions, displacements and velocities of all particles."""
        return {}

    def t_end(self) -> float | None:
        """A natural end time for explicit runs (used when effects.dynamics.t_end is not given)."""
        return None

    # ---- shared helpers for subclasses -----------------------------------------------------
    def exact_traction(self, x: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """sigma(x) n (elasticity) or grad u . n (Poisson) from the exact field, (n, ncomp)."""
        if self.kind == "poisson":
            return np.einsum("nij,nj->ni", self.exact_grad(x), normal)
        return np.einsum("nij,nj->ni", self.exact_stress(x), normal)

    def exact_dirichlet(self, part: str, components: tuple[int, ...] | None = None) -> BoundaryCondition:
        return BoundaryCondition(part, "dirichlet", self.exact_u, components)

    def exact_neumann(self, part: str) -> BoundaryCondition:
        return BoundaryCondition(part, "neumann", self.exact_traction)

    def exact_mixed(self, dirichlet: tuple[str, ...], neumann: tuple[str, ...]) -> list[BoundaryCondition]:
        """Exact displacement on the ``dirichlet`` parts, exact traction (flux) on the ``neumann`` ones."""
        return [self.exact_dirichlet(p) for p in dirichlet] + [self.exact_neumann(p) for p in neumann]


@dataclass
class _Registry:
    problems: dict[str, type[Problem]] = field(default_factory=dict)


REGISTRY = _Registry()


def register_problem(cls: type[Problem]) -> type[Problem]:
    """Class decorator: make a problem available to scenes under ``cls.name``."""
    REGISTRY.problems[cls.name] = cls
    return cls


def _library() -> dict[str, type[Problem]]:
    """name -> class of every registered problem, the library loaded first (``meshverify.problems``
    imports one module per problem, and each registers itself)."""
    import_module(f"{__package__}.problems")
    return REGISTRY.problems


def available() -> dict[str, type[Problem]]:
    """name -> problem class, for every registered problem."""
    return dict(_library())


def get_problem_class(name: str) -> type[Problem]:
    """The class registered under ``name``; SceneError naming the registered ones otherwise."""
    problems = _library()
    if name not in problems:
        raise SceneError("problem.name", name, sorted(problems), "is an unknown problem")
    return problems[name]


def make_problem(name: str, params: dict[str, Any] | None = None, material: Material | None = None) -> Problem:
    """The problem ``name`` with its default parameters updated by ``params`` (already validated),
    and the problem's default material for an elasticity problem given none."""
    cls = get_problem_class(name)
    full = {k: opt.default for k, opt in cls.parameters.items()}
    full.update(params or {})
    if cls.resolve_kind(full) == "elasticity" and material is None:
        material = Material(**cls.default_material)
    return cls(full, material)
