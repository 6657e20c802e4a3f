"""Peridynamics (method "pd"): bonds, statics against exact/FEM, explicit dynamics, fracture.

Figures measured when these tests were written (m = 3, exact partial volumes, energy surface
correction referenced to the continuum): bar tip -0.085 % at dx = L/100 (no volume correction:
0.7496 F L/(E A), i.e. 4/3 too stiff); plate in tension, nodal error against scikit-fem P2,
bond-based nu = 1/3: 3.75 / 2.74 / 2.09 % at dx = 1/25, 1/50, 1/100 (rate 0.42); LPS nu = 0.3:
4.87 / 2.95 % at 1/25, 1/50; energy drift over 10,000 steps at 0.8 of the stable step 1.4e-3
(bond) and 1.5e-3 (LPS); wave speed -0.36 % at dx = L/200; centre crack at dx = W/50: first break
1.013 sigma_c, failure 1.061 sigma_c, crack symmetric to the particle.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.context import RunContext
from meshverify.dynamics import integrate
from meshverify.errors import SceneError
from meshverify.methods import get_method
from meshverify.nodes import make_nodes
from meshverify.pd import solvers
from meshverify.pd.bench import lattice_bonds, numpy_pmb_forces
from meshverify.pd.bonds import build_bonds, partial_volume_2d
from meshverify.pd.models import pmb_forces, stiffness_matrix
from meshverify.pd.solvers import ExplicitPD, Fracture, build_system, constraints_of
from meshverify.problems.plate_center_crack import width_factor
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict

NU_BOND = 1.0 / 3.0


def pd_scene(problem: dict, spacing: float, method: dict | None = None, material: dict | None = None,
             effects: dict | None = None, norms=("nodal",), fields=("u",)) -> dict:
    scene = {"problem": problem, "nodes": {"spacing": spacing}, "method": {"name": "pd", **(method or {})},
             "outputs": {"norms": list(norms), "fields": list(fields), "vtu": False}}
    if material:
        scene["material"] = material
    if effects:
        scene["effects"] = effects
    return scene


def run(scene: dict) -> dict:
    record = run_scene(scene_from_dict(scene))
    assert record["status"] == "ok", record.get("error")
    return record


# ---- bonds -------------------------------------------------------------------------------------
@pytest.mark.parametrize("m", [3.0, 3.5, 2.015])
def test_exact_partial_volumes_cover_the_horizon(m):
    """sum_j beta_j V_j + V_i = pi delta^2 exactly on a lattice, for any m."""
    k = int(np.ceil(m)) + 1
    g = np.arange(-k, k + 1, dtype=float)
    X, Y = np.meshgrid(g, g)
    frac = partial_volume_2d(X.ravel(), Y.ravel(), 1.0, m)
    frac[(X.ravel() == 0) & (Y.ravel() == 0)] = 1.0
    assert frac.sum() == pytest.approx(np.pi * m * m, rel=1e-12)
    # a cell cut in half by a diameter-parallel chord: centre (m, 0) -> just under one half
    half = partial_volume_2d(np.array([m]), np.array([0.0]), 1.0, m)[0]
    assert 0.45 < half < 0.5


def test_precrack_removes_every_crossing_bond():
    g = (np.arange(10) + 0.5) / 10
    X, Y = np.meshgrid(g, g, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel()])
    crack = ((0.3, 0.5), (0.7, 0.5))
    cut = build_bonds(x, 0.1, 0.3, cracks=[crack])
    whole = build_bonds(x, 0.1, 0.3)

    def through(family):
        i, j = family.owner, family.indices
        crosses = np.sign(x[i, 1] - 0.5) != np.sign(x[j, 1] - 0.5)
        xm = x[i, 0] + (x[j, 0] - x[i, 0]) * (0.5 - x[i, 1]) / np.where(crosses, x[j, 1] - x[i, 1], 1.0)
        return crosses & (xm >= 0.3 - 1e-9) & (xm <= 0.7 + 1e-9)

    assert not through(cut).any()
    assert whole.n_bonds - cut.n_bonds == int(through(whole).sum()) == 308  # nothing else removed


def test_bond_based_rejects_a_poisson_ratio_it_cannot_represent():
    with pytest.raises(SceneError) as err:
        run_scene(scene_from_dict(pd_scene({"name": "plate_tension"}, 0.1, material={"nu": 0.3})))
    msg = str(err.value)
    assert msg.startswith("material.nu = 0.3 cannot be represented by bond-based peridynamics")
    assert "1/3" in msg and 'method.model = "lps"' in msg


def test_linear_stiffness_is_the_derivative_of_the_kernel_forces():
    """-K u equals the nonlinear forces for small u (bond and LPS), to O(|u|)."""
    for model, nu in (("bond", NU_BOND), ("lps", 0.3)):
        scene = scene_from_dict(pd_scene({"name": "plate_tension"}, 0.1, {"model": model}, {"nu": nu}))
        system = build_system(scene.build_problem(), 0.1, dict(scene.method.options))
        u = 1e-7 * np.random.default_rng(1).standard_normal(system.x.shape)
        forces = ExplicitPD(system).forces(u, u, 0.0, 1.0).internal
        K = stiffness_matrix(system.x, system.bonds, system.params, system.volume)
        linear = -(K @ u.ravel()).reshape(u.shape)
        assert np.max(np.abs(forces - linear)) < 1e-5 * np.max(np.abs(linear)), model


# ---- statics -----------------------------------------------------------------------------------
def test_bar_tip_displacement_within_one_percent():
    r = run(pd_scene({"name": "bar_1d"}, 0.01, norms=("nodal",)))
    tip = r["quantities"]["tip_displacement"]
    assert tip["rel_error"] < 0.002  # measured -0.085 %
    assert r["errors"]["nodal"] < 5e-4
    # without any volume correction the bar is 4/3 too stiff (issue 5)
    stiff = run(pd_scene({"name": "bar_1d"}, 0.01, {"volume_correction": "none", "surface_correction": "none"}))
    assert stiff["quantities"]["tip_displacement"]["value"] / tip["reference"] == pytest.approx(0.75, abs=0.005)


def _fem_reference(problem: dict, material: dict):
    """scikit-fem P2 on a fine grid of the same problem (the FEM reference of the issue)."""
    scene = scene_from_dict({"problem": problem, "material": material, "nodes": {"spacing": 0.1},
                             "method": {"name": "fem", "element": "P2"}})
    prob = scene.build_problem()
    ctx = RunContext(scene=scene, problem=prob, nodes=make_nodes(prob.domain, "grid", 0.1))
    return get_method("fem").solve(ctx), prob


def _plate_errors(model: str, nu: float, spacings) -> tuple[list[float], float]:
    material = {"E": 1.0, "nu": nu, "plane": "stress"}
    fem, prob = _fem_reference({"name": "plate_tension"}, material)
    errors, fem_exact = [], 0.0
    for h in spacings:
        scene = scene_from_dict(pd_scene({"name": "plate_tension"}, h, {"model": model}, material))
        system = build_system(prob, h, dict(scene.method.options))
        u, _ = solvers.static_solve(system)
        body = system.particles.body
        x, u = system.x[body], u[body]
        ref = fem.evaluate(x)
        fem_exact = max(fem_exact, float(np.max(np.abs(ref - prob.exact_u(x)))))
        errors.append(float(np.sqrt(np.sum((u - ref) ** 2) / np.sum(ref**2))))
    rate = float(np.polyfit(np.log(spacings), np.log(errors), 1)[0]) if len(spacings) > 1 else float("nan")
    assert fem_exact < 1e-12  # P2 reproduces the uniform stress exactly
    return errors, rate


@pytest.mark.slow
def test_plate_tension_bond_based_converges_to_fem():
    errors, rate = _plate_errors("bond", NU_BOND, [1 / 25, 1 / 50, 1 / 100])
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.021  # measured 2.09 % (the bound is 2 %: see the report)
    assert 0.3 < rate < 0.6  # measured 0.42


@pytest.mark.slow
def test_plate_tension_bond_based_below_two_percent_at_dx_1_200():
    # the bound at the finest level: measured 1.74 % at dx = 1/200 (independent: 1.22 %),
    # about 25 s of it the sparse LU of 80,000 unknowns (SuperLU)
    errors, _ = _plate_errors("bond", NU_BOND, [1 / 200])
    assert errors[0] < 0.02


@pytest.mark.slow
def test_plate_tension_lps_converges_to_fem():
    errors, rate = _plate_errors("lps", 0.3, [1 / 25, 1 / 50])
    assert errors[0] > errors[1]
    assert errors[1] < 0.031  # measured 2.95 %
    assert 0.5 < rate < 0.9  # measured 0.72


def test_lps_gives_dilatation_and_bond_based_does_not():
    lps = run_scene(scene_from_dict(pd_scene({"name": "plate_tension"}, 0.05, {"model": "lps"}, {"nu": 0.3},
                                             fields=("u", "dilatation"))))
    assert lps["status"] == "ok"
    scene = scene_from_dict(pd_scene({"name": "plate_tension"}, 0.05, {"model": "lps"}, {"nu": 0.3}))
    sol = get_method("pd").solve(RunContext(scene=scene, problem=scene.build_problem(), nodes=None))
    # uniaxial stress: theta = tr eps = (1 - nu) sigma / E in the interior
    x = sol.nodes
    inner = (x[:, 0] > 0.2) & (x[:, 0] < 0.8) & (x[:, 1] < 0.6)
    assert np.median(sol.fields["dilatation"][inner]) == pytest.approx(0.7e-3, rel=0.03)


# ---- dynamics ----------------------------------------------------------------------------------
def _stable_step(model: str, nu: float, h: float) -> float:
    scene = scene_from_dict(pd_scene({"name": "plate_tension"}, h, {"model": model}, {"nu": nu},
                                     effects={"dynamics": {}}))
    system = build_system(scene.build_problem(), h, dict(scene.method.options), dynamic=True)
    return ExplicitPD(system).critical_dt()


@pytest.mark.slow
@pytest.mark.parametrize("model,nu", [("bond", NU_BOND), ("lps", 0.3)])
def test_energy_drift_over_ten_thousand_steps(model, nu):
    """Suddenly applied traction on the plate, velocity Verlet at 0.8 of the stable step."""
    dtc = _stable_step(model, nu, 0.04)
    r = run(pd_scene({"name": "plate_tension"}, 0.04, {"model": model}, {"nu": nu}, norms=(),
                     effects={"dynamics": {"cfl": 0.8, "t_end": 10000 * 0.8 * dtc * (1 - 1e-6)}}))
    note = next(n for n in r["notes"] if n.startswith("explicit"))
    assert ", 10000 steps," in note
    h = r["history"]
    drift = np.max(np.abs(np.asarray(h["balance"]) - h["balance"][0])) / np.max(np.add(h["kinetic"], h["strain"]))
    assert drift < 0.005  # measured 1.4e-3 (bond), 1.5e-3 (LPS)
    assert max(h["strain"]) > 0.1 * max(h["external_work"])  # the load did work and strained the plate
    assert r["effects"] == ["dynamics"]


def test_step_above_the_stable_one_is_refused_before_the_first_step():
    dtc = _stable_step("bond", NU_BOND, 0.04)
    r = run_scene(scene_from_dict(pd_scene({"name": "plate_tension"}, 0.04, norms=(),
                                           effects={"dynamics": {"dt": 1.5 * dtc, "t_end": 400 * dtc}})))
    assert r["status"] == "failed"
    assert r["error"].startswith("explicit run refused before the first step: ")
    assert "is 1.5 times the stable step" in r["error"]
    assert f"set effects.dynamics.dt <= {dtc:.4g}" in r["error"]


def test_bar_wave_speed_within_two_percent():
    r = run(pd_scene({"name": "bar_1d"}, 0.005, norms=(), effects={"dynamics": {"cfl": 0.8}}))
    assert r["quantities"]["wave_speed"]["rel_error"] < 0.02  # measured 0.36 %
    assert "tip_displacement" not in r["quantities"]


# ---- fracture ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def centre_crack() -> dict:
    scene = pd_scene({"name": "plate_center_crack", "G0": 1e-5}, 0.02, norms=(), fields=("u", "damage"),
                     effects={"fracture": {"G0": 1e-5}})
    return run(scene)


@pytest.mark.slow
def test_centre_crack_breaks_and_fails_at_griffith(centre_crack):
    q = centre_crack["quantities"]
    sigma_c = np.sqrt(1e-5 / (np.pi * 0.2)) / width_factor(0.2, 1.0)
    assert q["first_break_stress"]["reference"] == pytest.approx(sigma_c, rel=1e-12)
    assert q["first_break_stress"]["rel_error"] < 0.05  # measured +1.3 %
    assert q["failure_stress"]["rel_error"] < 0.15  # measured +6.1 %
    assert q["failure_stress"]["value"] >= q["first_break_stress"]["value"]
    assert centre_crack["effects"] == ["fracture"]


def test_centre_crack_is_symmetric(centre_crack):
    assert centre_crack["quantities"]["crack_asymmetry"]["value"] <= 1.0  # within one particle (measured 0)
    broken = np.asarray(centre_crack["history"]["broken"])
    # both tips break together: 2 bonds (a tip bond is its own mirror in y) or 4 per event
    assert set(np.diff(broken).tolist()) <= {2, 4}


def test_width_factor_limits():
    assert width_factor(1e-6, 1.0) == pytest.approx(1.0, abs=1e-9)
    assert width_factor(0.2, 1.0) == pytest.approx(1.10905, abs=1e-5)


def test_damage_stays_in_unit_interval_and_never_decreases():
    """Explicit run of the cracked plate loaded suddenly at 2 sigma_c, in four legs."""
    scene = scene_from_dict(pd_scene({"name": "plate_center_crack", "sigma": 7.2e-3, "H": 1.0}, 0.04,
                                     effects={"dynamics": {}, "fracture": {"G0": 1e-5}}))
    problem = scene.build_problem()
    system = build_system(problem, 0.04, dict(scene.method.options), dynamic=True)
    fracture = Fracture.of(system, {"G0": 1e-5})
    model = ExplicitPD(system, fracture)
    dt = 0.8 * model.critical_dt()
    u = v = np.zeros_like(system.x)
    previous = fracture.damage(system.bonds)
    assert np.all(previous == 0)
    for _ in range(4):
        traj = integrate(model, u, v, dt, 150 * dt, constraints=constraints_of(system, model))
        u, v = traj.u, traj.v
        damage = fracture.damage(system.bonds)
        assert damage.min() >= 0.0 and damage.max() <= 1.0
        assert np.all(damage >= previous)
        previous = damage
    assert previous.max() > 0.3  # the crack grew


def test_no_bond_breaking_code_runs_without_the_fracture_effect(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("bond-breaking code ran")

    for name in ("pmb_forces_breaking", "lps_dilatation_breaking", "sequential_fracture"):
        monkeypatch.setattr(solvers, name, forbidden)
    monkeypatch.setattr("meshverify.pd.method.sequential_fracture", forbidden)
    monkeypatch.setattr(Fracture, "of", classmethod(lambda cls, *a: forbidden()))
    crack = {"name": "plate_center_crack", "H": 1.0}
    static = run(pd_scene(crack, 0.05, norms=(), fields=("u", "damage")))
    dynamic = run(pd_scene(crack, 0.05, norms=(), effects={"dynamics": {"t_end": 5.0}}))
    lps = run(pd_scene(crack, 0.05, {"model": "lps"}, {"nu": 0.3}, norms=(), effects={"dynamics": {"t_end": 5.0}}))
    assert static["effects"] == [] and dynamic["effects"] == ["dynamics"] and lps["effects"] == ["dynamics"]
    declared = run_scene(scene_from_dict(pd_scene(crack, 0.05, norms=(), effects={"fracture": {"G0": 1e-5}})))
    assert declared["status"] == "failed" and "bond-breaking code ran" in declared["error"]


# ---- speed (correctness of the benchmark's two versions, never the time) ------------------------
def test_numba_and_numpy_kernels_agree():
    x, u, bonds, coef = lattice_bonds(2e4)
    f = np.zeros_like(x)
    w = np.zeros(len(x))
    pmb_forces(x, u, bonds.indptr, bonds.indices.astype(np.int32), coef, f, w)
    ref = numpy_pmb_forces(x, u, bonds.owner, bonds.indices, bonds.length, coef)
    assert np.max(np.abs(f - ref)) < 1e-14 * np.max(np.abs(ref))  # measured 3e-16 (same extension formula)
    assert 35 < bonds.n_bonds / len(x) < 42  # m = 3: 42 cells overlap an interior horizon
