"""Effects as terms of every engine (issue 22): a declared effect runs, or the scene is refused at
load, or the run fails; a generic term (a body force, a nodal force) runs in every engine that
applies it without the engine naming the effect."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import meshverify as mv
from meshverify.effects import EFFECTS, Effect, register_effect
from meshverify.errors import SceneError
from meshverify.methods import _METHODS, get_method, register_method

T_END = 4e-6  # s: a short flight of the Taylor bar (no wall: a free body)
G = -2.0e7    # m/s^2: large, so 1/2 g t^2 = 0.16 mm is well above round-off of the 227 m/s flight

#: one free body per explicit engine: the Taylor bar without its wall (axisymmetric for RKPM and FEM,
#: the plane-strain half plate for SPH and LPS peridynamics)
ENGINES = {
    "rkpm-scni": ({"name": "rkpm", "integration": "scni"}, True),
    "fem-Q1": ({"name": "fem", "element": "Q1"}, True),
    "sph-tl": ({"name": "sph"}, False),
    "pd-lps": ({"name": "pd", "model": "lps"}, False),
}


def _bar(method: dict, axisymmetric: bool, effects: dict, plasticity: bool = False) -> dict:
    extra = {"plasticity": {"yield_stress": 0.4e9, "hardening": 0.1e9}} if plasticity else {}
    return {"problem": {"name": "taylor_bar", "axisymmetric": axisymmetric}, "method": method,
            "nodes": {"kind": "grid", "spacing": 0.64e-3},
            "effects": {"dynamics": {"cfl": 0.9, "t_end": T_END}, **extra, **effects}, "outputs": {"vtu": False}}


@pytest.mark.parametrize("engine", list(ENGINES))
def test_a_free_body_under_gravity_falls_half_g_t_squared(engine):
    method, axisymmetric = ENGINES[engine]
    plain = mv.run(mv.scene_from_dict(_bar(method, axisymmetric, {})))
    fall = mv.run(mv.scene_from_dict(_bar(method, axisymmetric, {"gravity": {"g": [0.0, G]}})))
    assert plain.status == fall.status == "ok", (plain.error, fall.error)
    assert "gravity" in fall.record["effects"] and "gravity" in fall.record["effect_timings"]
    t, dt = fall.record["dynamics"]["t_end"], fall.record["dynamics"]["dt"]
    assert T_END * (1 - 1e-9) <= t <= T_END + dt  # fixed-step engines end on the first step past t_end
    expected = 0.5 * G * t * t
    du = fall.values - plain.values
    # velocity Verlet is exact for a constant acceleration, and every node gets m_I g / m_I = g
    assert np.abs(du[:, 1] - expected).max() <= 1e-10 * abs(expected)
    assert np.abs(du[:, 0]).max() <= 1e-10 * abs(expected)


@pytest.fixture
def uniform_pull():
    """A new body-force effect: one class, no method edits (the generic term is all it has)."""

    @register_effect
    class UniformPull(Effect):
        name = "test_uniform_pull"
        doc = "a throw-away uniform body force b = (0, q) per unit volume"
        kinds = frozenset({"elasticity"})
        dimensions = frozenset({2})
        params = {}
        body_force = staticmethod(lambda params, material, x: np.tile([0.0, 3.0e11], (len(x), 1)))

    yield 3.0e11
    del EFFECTS["test_uniform_pull"]


@pytest.mark.parametrize("engine", ["rkpm-scni", "fem-Q1", "sph-tl"])
def test_a_new_body_force_effect_shifts_the_bar_by_half_b_over_rho_t_squared(engine, uniform_pull):
    method, axisymmetric = ENGINES[engine]
    # with J2 plasticity declared too: a rigid flight never yields, so the shift is the body force's alone
    plain = mv.run(mv.scene_from_dict(_bar(method, axisymmetric, {}, plasticity=True)))
    pulled = mv.run(mv.scene_from_dict(_bar(method, axisymmetric, {"test_uniform_pull": {}}, plasticity=True)))
    assert plain.status == pulled.status == "ok", (plain.error, pulled.error)
    assert "test_uniform_pull" in pulled.record["effects"]
    rho = pulled.record["scene"]["material"]["rho"]
    t = pulled.record["dynamics"]["t_end"]
    top = lambda r: float(np.max(r.nodes[:, 1] + r.values[:, 1]))  # noqa: E731 - the bar's far end
    assert top(pulled) - top(plain) == pytest.approx(0.5 * uniform_pull / rho * t * t, rel=1e-6)


def test_damping_settles_a_cantilever_under_its_own_weight_to_its_static_sag():
    """PD (LPS) cantilever (the Timoshenko beam without its end load) under gravity, explicit with
    mass-proportional damping c = 40 / s (first period about 0.2 s) to t = 1 s, against the static
    solve of the same particles, bonds and held layer (``build_system(..., dynamic=True)``: the static
    scene clamps with image particles instead, a different discretisation of the support)."""
    from meshverify.pd.solvers import build_system, static_solve

    g = -50.0  # small enough that the sag (L / 500) stays in the linear range of the static solve
    scene = mv.scene_from_dict({
        "problem": {"name": "timoshenko_beam", "P": 0.0}, "method": {"name": "pd", "model": "lps"},
        "nodes": {"spacing": 1.5}, "material": {"rho": 1.0}, "outputs": {"vtu": False, "norms": []},
        "effects": {"gravity": {"g": [0.0, g]}, "dynamics": {"t_end": 1.0, "cfl": 0.9},
                    "damping": {"coefficient": 40.0}}})
    settled = mv.run(scene)
    assert settled.status == "ok" and {"damping", "gravity"} <= set(settled.record["effects"])
    system = build_system(scene.build_problem(), 1.5, dict(scene.method.options), dynamic=True)
    body = system.particles.body
    system.body_force[body] += np.array([0.0, g])  # rho g with rho = 1
    static = static_solve(system)[0][body]
    assert np.abs(settled.values - static).max() <= 0.01 * np.abs(static).max()  # measured 0.10 %
    assert np.abs(static[:, 1]).max() > 0.05  # a real sag (0.094 at the tip)


def test_gravity_runs_in_the_newmark_transient_and_is_linear_in_g():
    def tip(g):
        r = mv.run(mv.scene_from_dict({
            "problem": {"name": "oscillating_plate"}, "method": {"name": "fem", "element": "P1"},
            "nodes": {"spacing": 0.005}, "outputs": {"vtu": False},
            "effects": {"dynamics": {}, **({"gravity": {"g": [0.0, g]}} if g else {})}}))
        assert r.status == "ok" and ("gravity" in r.record["effects"]) == bool(g)
        return np.asarray(r.record["history"]["tip_uy"])

    free, one, two = tip(0.0), tip(-9.81), tip(-19.62)
    sag = one - free
    assert sag.min() < -1e-4  # the plate sags under its weight (superposed on its free vibration)
    assert np.abs((two - free) - 2 * sag).max() <= 1e-9 * np.abs(sag).max()  # a linear system: linear in g


@pytest.mark.parametrize("scene, message", [
    ({"problem": {"name": "plate_tension"}, "method": {"name": "fem"}, "effects": {"plasticity": {"yield_stress": 1.0}}},
     "effects.plasticity = {'yield_stress': 1.0} is not supported by method 'fem' in a static run; allowed: no "
     "installed method supports it in static runs yet"),
    ({"problem": {"name": "plate_tension"}, "method": {"name": "rkpm"}, "effects": {"contact": {}}},
     "effects.contact = {} is not supported by method 'rkpm' in a static run; allowed: no installed method "
     "supports it in static runs yet"),
    ({"problem": {"name": "plate_tension"}, "method": {"name": "rkpm"}, "effects": {"damping": {"coefficient": 1.0}}},
     "effects.damping = {'coefficient': 1.0} does not act in a static run (declare effects.dynamics for an "
     "explicit run); allowed: explicit runs"),
    ({"problem": {"name": "bar_1d"}, "method": {"name": "pd"}, "effects": {"gravity": {}}},
     "effects.gravity = {} does not apply to a 1D problem; allowed: problems of dimension 2"),
])
def test_a_declared_effect_that_cannot_run_is_refused_at_load(scene, message):
    with pytest.raises(SceneError) as info:
        mv.scene_from_dict({"nodes": {"spacing": 0.1}, **scene})
    assert str(info.value) == message


def test_a_declared_effect_that_did_not_run_fails_the_run():
    """The guard: a method that claims a term its engine never applies (here FEM claiming nodal
    forces in explicit runs, which its Newmark transient does not apply) gets a failed run, not ok."""
    fem = get_method("fem")
    register_method(replace(fem, terms={**fem.terms, "explicit": fem.terms["explicit"] | {"nodal_force"}}))
    try:
        r = mv.run(mv.scene_from_dict({
            "problem": {"name": "oscillating_plate"}, "method": {"name": "fem", "element": "P1"},
            "nodes": {"spacing": 0.01}, "outputs": {"vtu": False},
            "effects": {"dynamics": {"t_end": 0.01}, "damping": {"coefficient": 1.0}}}))
    finally:
        _METHODS["fem"] = fem
    assert r.status == "failed" and r.error.startswith(
        "the declared effect damping did not run in method 'fem' (its engine for this run never applied it)")
