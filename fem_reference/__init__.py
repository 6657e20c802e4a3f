"""scikit-fem reference solutions for meshverify: the only package that imports skfem.

``register()`` (entry point ``meshverify.methods: fem = "fem_reference:register"``) adds the
method "fem" to meshverify's registry. Importing this package is cheap: skfem is imported the
first time a FEM run (or a reference computation) actually happens.

[method] keys of a scene with ``name = "fem"``:

- ``element``: "P1" | "P2" (triangles) | "Q1" | "Q2" (quadrilaterals), default "P1";
- ``solver``: "auto" | "direct" | "amg", default "auto" (direct SuperLU below 1e6 unknowns,
  else pyamg smoothed aggregation + CG, relative tolerance 1e-10);
- ``intorder``: quadrature degree, 0 = skfem's default (twice the element degree).

Modules: ``mesh`` (meshes from node sets), ``solver`` (assembly, boundary conditions, solve),
``solution`` (FemSolution), ``reference`` (reference values such as Cook's membrane).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from meshverify.methods import Method, register_method
from meshverify.schema import Option

if TYPE_CHECKING:
    from meshverify.context import RunContext

    from .solution import FemSolution

__all__ = ["OPTIONS", "register", "solve", "cooks_reference", "richardson"]

OPTIONS: dict[str, Option] = {
    "element": Option("str", "P1", "finite element: P1/P2 triangles, Q1/Q2 quadrilaterals",
                      choices=("P1", "P2", "Q1", "Q2")),
    "solver": Option("str", "auto", "linear solver: auto (direct below 1e6 unknowns, else AMG-CG), "
                     "direct (SuperLU), amg (pyamg smoothed aggregation + CG, rtol 1e-10)",
                     choices=("auto", "direct", "amg")),
    "intorder": Option("int", 0, "quadrature degree; 0 = skfem's default (twice the element degree)",
                       low=0, high=30, low_inclusive=True, high_inclusive=True),
}


def _order(options: dict[str, Any]) -> int:
    return 2 if options.get("element") in ("P2", "Q2") else 1


def solve(ctx: RunContext) -> FemSolution:
    """Run the "fem" method for one RunContext (see ``fem_reference.solver.solve``)."""
    from .solver import solve as _solve

    return _solve(ctx)


def cooks_reference(*args: Any, **kwargs: Any) -> dict[str, Any]:
    """Cook's membrane reference value; see ``fem_reference.reference.cooks_reference``."""
    from .reference import cooks_reference as _cooks

    return _cooks(*args, **kwargs)


def richardson(*args: Any, **kwargs: Any) -> dict[str, float]:
    """Richardson extrapolation from three levels; see ``fem_reference.reference.richardson``."""
    from .reference import richardson as _rich

    return _rich(*args, **kwargs)


FEM_METHOD = Method(
    name="fem",
    solve=solve,
    options=OPTIONS,
    effects=frozenset({"gravity"}),
    order=_order,
    description="scikit-fem reference: Lagrange P1/P2 triangles or Q1/Q2 quads on the scene's nodes",
)


def register() -> Method:
    """Register the "fem" method with meshverify (idempotent); returns the Method."""
    return register_method(FEM_METHOD)
