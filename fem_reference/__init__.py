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
    """Run the "fem" method for one RunContext (see ``fem_reference.solver.solve``); with
    ``effects.dynamics`` declared, the Newmark transient of ``fem_reference.dynamics``."""
    if "dynamics" in ctx.scene.effects:
        return _solve_dynamics(ctx)
    from .solver import solve as _solve

    return _solve(ctx)


def _solve_dynamics(ctx: RunContext):
    """The oscillating plate's free vibration (P1/P2, average-acceleration Newmark, dt = T_1 / 200
    unless effects.dynamics.dt is given) from the problem's initial velocity, on a structured mesh
    with H / spacing elements through the thickness; the first modal period goes into the notes."""
    import numpy as np

    from meshverify.errors import SceneError
    from meshverify.solution import ParticleSolution

    from .dynamics import cantilever_modes, cantilever_transient

    problem, opts = ctx.problem, ctx.options
    if problem.name != "oscillating_plate":
        raise SceneError("effects.dynamics", dict(ctx.scene.effects["dynamics"]), "problem 'oscillating_plate'",
                         f"is not available for method 'fem' on problem {problem.name!r}")
    element = opts.get("element", "P1")
    if element not in ("P1", "P2"):
        raise SceneError("method.element", element, "'P1', 'P2'", "is not available for fem dynamics")
    m = problem.material
    geo = {"L": float(problem.L), "H": float(problem.H), "E": m.E, "nu": m.nu, "rho": m.rho, "plane": m.plane,
           "n_thick": max(1, round(float(problem.H) / ctx.scene.nodes.spacing)), "element": element}
    dyn = ctx.scene.effects["dynamics"]
    t_end = dyn.get("t_end") or problem.t_end()
    with ctx.phase("solve"), ctx.effect("dynamics"):
        res = cantilever_transient(lambda x: problem.initial_velocity(x)[:, 1], t_end, dyn.get("dt"), **geo)
    with ctx.phase("post"):
        modes = cantilever_modes(n_modes=1, **geo)
        ctx.notes.append(f"fem dynamics: {element}, {res['n_dof']} free dofs, {res['n_steps']} Newmark steps of "
                         f"dt = {res['dt']:.4g}; first modal period {modes['period'][0]:.6g} s; energy drift "
                         f"{res['energy_drift']:.2e}")
        history = {"t": res["t"], "tip_uy": res["tip_uy"], "balance": res["energy"]}
        x = res["vertices"]
        u = res["u_vertices"] if res["u_vertices"] is not None else np.zeros_like(x)
        fields = {"velocity": res["v_vertices"] if res["v_vertices"] is not None else np.zeros_like(x)}
        info = {"steps": res["n_steps"], "dt": res["dt"], "energy_drift": res["energy_drift"],
                "modal_period": float(modes["period"][0]), "t_end": float(t_end)}
    return ParticleSolution("fem", x, u, fields, history, [], info)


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
    effects=frozenset({"gravity", "dynamics"}),
    order=_order,
    label=lambda o: f"fem-{o.get('element', 'P1')}",
    analyses=frozenset({"static", "explicit"}),
    explicit_problems=frozenset({"oscillating_plate", "taylor_bar"}),
    description="scikit-fem reference: Lagrange P1/P2 triangles or Q1/Q2 quads on the scene's nodes",
)


def register() -> Method:
    """Register the "fem" method with meshverify (idempotent); returns the Method."""
    return register_method(FEM_METHOD)
