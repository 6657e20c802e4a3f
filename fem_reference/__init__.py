"""scikit-fem reference solutions for meshverify: the only package that imports skfem.

``register()`` (entry point ``meshverify.methods: fem = "fem_reference:register"``) adds the
method "fem" to meshverify's registry. Importing this package is cheap: skfem is imported the
first time a FEM run (or a reference computation) actually happens.

[method] keys of a scene with ``name = "fem"``:

- ``element``: "P1" | "P2" (triangles) | "Q1" | "Q2" (quadrilaterals), default "P1";
- ``solver``: "auto" | "direct" | "amg" | "skfem", default "auto" (direct SuperLU below 1e6 unknowns,
  else pyamg smoothed aggregation + CG, relative tolerance 1e-10); "skfem" is scikit-fem's own
  default solve (``skfem.solve``: scipy's ``spsolve``), the yardstick of ``meshverify bench``;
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
                     "direct (SuperLU), amg (pyamg smoothed aggregation + CG, rtol 1e-10), skfem (scikit-fem's "
                     "default solve, scipy spsolve: the bench's yardstick)",
                     choices=("auto", "direct", "amg", "skfem")),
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
    """The Taylor bar goes to ``_solve_impact`` (explicit Q4). Otherwise the oscillating plate's
    free vibration (P1/P2, average-acceleration Newmark, dt = T_1 / 200 unless effects.dynamics.dt
    is given) from the problem's initial velocity, on a structured mesh with H / spacing elements
    through the thickness; the first modal period goes into the notes."""
    import numpy as np

    from meshverify.errors import SceneError
    from meshverify.solution import ParticleSolution

    from .dynamics import cantilever_modes, cantilever_transient

    problem, opts = ctx.problem, ctx.options
    if problem.name == "taylor_bar":
        return _solve_impact(ctx)
    for name in ("plasticity", "contact"):
        if name in ctx.scene.effects:
            raise SceneError(f"effects.{name}", dict(ctx.scene.effects[name]), "problem 'taylor_bar'",
                             f"is supported by method 'fem' only on problem 'taylor_bar', not {problem.name!r}")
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
        res = cantilever_transient(lambda x: problem.initial_velocity(x)[:, 1], t_end, dyn.get("dt"), **geo,
                                   body_force=ctx.body_force if ctx.scene.effects else None)
    with ctx.phase("post"):
        modes = cantilever_modes(n_modes=1, **geo)
        history = {"t": res["t"], "tip_uy": res["tip_uy"], "balance": res["energy"]}
        x = res["vertices"]
        u = res["u_vertices"] if res["u_vertices"] is not None else np.zeros_like(x)
        fields = {"velocity": res["v_vertices"] if res["v_vertices"] is not None else np.zeros_like(x)}
        # the step that ran is the step asked for (effects.dynamics.dt) or T_1 / 200; cfl does not apply
        info = {"steps": res["n_steps"], "dt": res["dt"], "dt_requested": dyn.get("dt"), "integrator": "newmark",
                "dt_source": "effects.dynamics.dt" if dyn.get("dt") else "T_1 / 200 (implicit: cfl does not apply)",
                "energy_drift": res["energy_drift"], "modal_period": float(modes["period"][0]),
                "t_end": res["t_end"]}
        ctx.notes.append(f"fem dynamics: {element}, {res['n_dof']} free dofs, {res['n_steps']} Newmark steps of "
                         f"dt = {res['dt']:.4g} ({info['dt_source']}); first modal period {modes['period'][0]:.6g} s; "
                         f"energy drift {res['energy_drift']:.2e}")
    return ParticleSolution("fem", x, u, fields, history, [], info)


def _solve_impact(ctx: RunContext):
    """The Taylor bar with explicit mean-dilatation Q4 (``fem_reference.explicit.bar_impact``):
    n_r = round(R0 / nodes.spacing) elements across the radius, n_r round(L0 / R0) along the bar;
    variable step effects.dynamics.cfl x the engine's stable step unless effects.dynamics.dt fixes it;
    J2 plasticity and the rigid wall only when declared. The time of each declared effect (the
    plasticity update, the wall) is recorded apart from the rest of the dynamics."""
    import numpy as np

    from meshverify.errors import SceneError
    from meshverify.indicators import block_average
    from meshverify.solid.j2 import von_mises
    from meshverify.solution import ParticleSolution

    from .explicit import bar_impact

    problem, opts, effects = ctx.problem, ctx.options, ctx.declared_effects
    if opts.get("element") != "Q1":
        raise SceneError("method.element", opts.get("element"), "'Q1'",
                         "is not available for fem on problem 'taylor_bar' (explicit mean-dilatation Q4)")
    p, m = problem.params, problem.material
    R0, L0 = float(p["R0"]), float(p["L0"])
    n_r = max(1, round(R0 / ctx.scene.nodes.spacing))
    dyn = effects["dynamics"]
    t_end = dyn.get("t_end") or problem.t_end()
    with ctx.phase("solve"), ctx.effect("dynamics"):
        res = bar_impact(R0=R0, L0=L0, v0=float(p["v0"]), n_r=n_r, E=m.E, nu=m.nu, rho=m.rho,
                         plasticity=effects.get("plasticity"), contact=effects.get("contact"), t_end=t_end,
                         cfl=float(dyn.get("cfl", 0.5)), dt=dyn.get("dt"), axisymmetric=bool(p["axisymmetric"]),
                         frames=ctx.scene.outputs.frames, load=ctx.explicit_load)
    spent = 0.0
    for name in ("plasticity", "contact"):  # each declared effect's own seconds, out of the dynamics
        if name in effects:
            ctx.effects_ran[name] = ctx.effects_ran.get(name, 0.0) + res["timings"][name]
            spent += res["timings"][name]
    ctx.effects_ran["dynamics"] -= spent
    with ctx.phase("post"):
        traj, model, X = res["trajectory"], res["model"], res["X"]
        sig = res["sigma"]
        nodal = model.nodal_average
        fields = {"velocity": traj.v, "eps_p": res["eps_p_nodal"],
                  "stress": nodal(np.column_stack([sig[:, 0, 0], sig[:, 1, 1], sig[:, 0, 1], sig[:, 2, 2]])),
                  "von_mises": nodal(von_mises(sig)),
                  "volume": np.asarray(res["ops"].Phi.T @ res["weights"]).ravel()}
        history = {k: np.asarray(v) for k, v in traj.history.items()}
        info = traj.summary()
        info.update({"n_r": res["n_r"], "n_z": res["n_z"], "elements": res["n_r"] * res["n_z"],
                     "eps_p_max": float(np.max(res["eps_p"])), "energy0": res["energy0"],
                     "eps_p_block": block_average(res["points"], res["weights"], res["eps_p"], R0, L0),
                     "energy": res["energies"], "threads": model.threads,
                     "variable_step": dyn.get("dt") is None})
        if res["wall"] is not None:
            w = res["wall"]
            info["contact"] = {"impulse": w.impulse, "t_first": w.t_first, "t_last": w.t_last,
                               "contact_loss": res["energies"]["contact_loss"]}
        frames = [(t, {"u": u, "velocity": v}) for t, u, v in traj.frames]
        ctx.notes.append(f"fem explicit: {res['n_r']} x {res['n_z']} mean-dilatation Q4, {traj.steps} steps "
                         f"(smallest dt {traj.dt:.3g}, stable {traj.dt_critical:.3g}), energy balance drift "
                         f"{traj.energy_drift:.2e}")
    return ParticleSolution("fem", X, traj.u, fields, history, frames, info)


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
    effects={"static": frozenset(), "explicit": frozenset({"dynamics", "plasticity", "contact"})},
    # explicit: the Verlet engine of the Taylor bar would take nodal forces too; the Newmark
    # transient of the plate takes body forces only, so the method offers what both apply
    terms={"static": frozenset({"body_force"}), "explicit": frozenset({"body_force"})},
    reference=True,
    footprint=lambda o, dimension, n: (4.0, 19.0) if o.get("element", "P1") in ("P2", "Q2") else (1.0, 9.0),
    direct_solve=lambda o, explicit: not explicit,
    patch_row=lambda o: {"integration": o.get("element", "P1"), "order": int(o.get("element", "P1")[1]),
                         "cells": None, "variant": o.get("element", "P1")},
    order=_order,
    label=lambda o: f"fem-{o.get('element', 'P1')}",
    analyses=frozenset({"static", "explicit"}),
    explicit_problems=frozenset({"oscillating_plate", "taylor_bar"}),
    description="scikit-fem reference: Lagrange P1/P2 triangles or Q1/Q2 quads on the scene's nodes",
)


def register() -> Method:
    """Register the "fem" method with meshverify (idempotent); returns the Method."""
    return register_method(FEM_METHOD)
