"""Peridynamics in 3D: the block in uniaxial tension (bond-based PMB and LPS), 3D partial volumes,
the 3D micromodulus, the bond-based Poisson's ratio check.

Figures measured when these tests were written (m = 3, exact-along-x partial volumes, block
1 x 0.5 x 0.5, E = 1, relative nodal error of the body particles against the exact field):
bond-based nu = 1/4 with the energy surface correction 11.27 / 7.74 / 5.95 % at dx = 1/8, 1/12, 1/16
(4.82 % at 1/20, 4.07 % at 1/24); LPS (no surface correction) nu = 0.25: 32.48 / 21.89 / 16.89 %
(13.72 % at 1/20), nu = 0.3: 33.40 / 22.52 / 17.40 %. The LPS error is the free lateral faces:
with delta = 3 dx and W = 0.5 nearly every particle is within a horizon of one, and the truncated
family biases theta (sum w xi xi^T != m/3 I there); mid-block the axial strain is 0.836 sigma/E.
Isotropic expansion, interior particle, c = 18K/(pi delta^4): PD energy / (9/2 K e^2) = 1.01778
(no volume correction: 1.12085).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshverify.errors import SceneError
from meshverify.material import Material
from meshverify.pd import solvers
from meshverify.pd.bonds import partial_volume_3d
from meshverify.pd.method import OPTIONS
from meshverify.pd.models import interior_stencil, pmb_forces_3d, stiffness_matrix
from meshverify.problems import make_problem
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict

DEFAULTS = {k: o.default for k, o in OPTIONS.items()}


def block_system(model: str, nu: float, dx: float, **opts) -> tuple:
    problem = make_problem("block_3d_tension", {}, Material(E=1.0, nu=nu))
    return problem, solvers.build_system(problem, dx, {**DEFAULTS, "model": model, **opts})


def block_error(model: str, nu: float, dx: float) -> float:
    """Relative nodal error sqrt(sum |u - u_exact|^2 / sum |u_exact|^2) over the body particles."""
    problem, system = block_system(model, nu, dx)
    u, _ = solvers.static_solve(system)
    body = system.particles.body
    exact = problem.exact_u(system.x[body])
    return float(np.sqrt(np.sum((u[body] - exact) ** 2) / np.sum(exact**2)))


@pytest.mark.parametrize("m", [3.0, 3.5])
def test_partial_volumes_3d_cover_the_ball(m):
    """sum_j beta_j V_j + V_i = 4/3 pi delta^3 on a lattice (chord exact in x, 64^2 samples in y, z)."""
    k = int(np.ceil(m)) + 1
    g = np.arange(-k, k + 1, dtype=float)
    X, Y, Z = np.meshgrid(g, g, g)
    frac = partial_volume_3d(X.ravel(), Y.ravel(), Z.ravel(), 1.0, m)
    assert frac.sum() == pytest.approx(4.0 / 3.0 * np.pi * m**3, rel=1e-4)  # measured 9e-6 (m = 3)
    assert frac.max() == 1.0 and frac.min() == 0.0


def test_block_particles_and_layers():
    problem, system = block_system("bond", 0.25, 1 / 8)
    p = system.particles
    assert system.x.shape[1] == 3 and p.n_body == 8 * 4 * 4
    assert p.layers["left"].sum() == p.layers["right"].sum() == 3 * 4 * 4
    assert np.all(system.x[p.layers["right"], 0] > 1.0) and np.all(system.x[p.layers["left"], 0] < 0.0)
    # the load layer carries the whole force sigma W^2 along x
    total = np.sum(system.body_force[:, 0] * system.volume)
    assert total == pytest.approx(float(problem.sigma) * 0.25, rel=1e-12)


def test_micromodulus_reproduces_the_bulk_energy_of_an_isotropic_expansion():
    """u = e x: every bond has s = e, W_i = c e^2 / 4 sum_j |xi| beta_j V_j; the continuum W = 9/2 K e^2."""
    problem, system = block_system("bond", 0.25, 1 / 16, surface_correction="none")
    e = 1e-4
    f, w = np.zeros_like(system.x), np.zeros(len(system.x))
    pmb_forces_3d(system.x, np.ascontiguousarray(e * system.x), system.bonds.indptr, system.bonds.indices,
                  system.params["coef"], f, w)
    centre = int(np.argmin(np.linalg.norm(system.x - [0.5, 0.25, 0.25], axis=1)))
    assert system.params["c"] == pytest.approx(18 * system.material.bulk3d / (np.pi * (3 / 16) ** 4), rel=1e-14)
    ratio = w[centre] / (4.5 * system.material.bulk3d * e**2)
    assert ratio == pytest.approx(1.0178, abs=5e-4)  # measured 1.01778: the discrete m = 3 lattice
    assert np.max(np.abs(f[centre])) < 1e-9 * np.max(np.abs(f))  # a full family feels no net force
    # the same ratio from the lattice moments; without volume correction 12 % too stiff
    assert interior_stencil(1 / 16, 3 / 16, dim=3)["isotropic"] / (math.pi * (3 / 16) ** 4) == pytest.approx(ratio)
    assert interior_stencil(1.0, 3.0, "none", dim=3)["isotropic"] / (math.pi * 81) == pytest.approx(1.1208, abs=5e-4)


@pytest.mark.parametrize("model,nu", [("bond", 0.25), ("lps", 0.3)])
def test_3d_kernels_match_the_linearised_stiffness(model, nu):
    _, system = block_system(model, nu, 1 / 8)
    u = 1e-7 * np.random.default_rng(3).standard_normal(system.x.shape)
    forces = solvers.ExplicitPD(system).forces(u, u, 0.0, 1.0).internal
    K = stiffness_matrix(system.x, system.bonds, system.params, system.volume)
    linear = -(K @ u.ravel()).reshape(u.shape)
    assert np.max(np.abs(forces - linear)) < 1e-5 * np.max(np.abs(linear))
    if model == "lps":  # the 3D fast assembly equals the general one (D^T W D formed explicitly)
        K_gen = stiffness_matrix(system.x, system.bonds, system.params, system.volume,
                                 intact=np.ones(system.bonds.n_bonds))
        assert abs(K - K_gen).max() < 1e-12 * abs(K_gen).max()


@pytest.mark.parametrize("model,nu,finest", [("bond", 0.25, 0.0595), ("lps", 0.25, 0.1689),
                                             ("lps", 0.3, 0.1740)])
@pytest.mark.slow
def test_block_error_decreases_under_refinement(model, nu, finest):
    errors = [block_error(model, nu, dx) for dx in (1 / 8, 1 / 12, 1 / 16)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] == pytest.approx(finest, abs=0.002)  # measured, see the module docstring
    rate = float(np.polyfit(np.log([1 / 8, 1 / 12, 1 / 16]), np.log(errors), 1)[0])
    assert 0.7 < rate < 1.1  # measured 0.92 (bond), 0.95 (LPS 0.25), 0.94 (LPS 0.3)


def test_bond_based_3d_rejects_a_poisson_ratio_other_than_a_quarter():
    scene = {"problem": {"name": "block_3d_tension"}, "material": {"nu": 0.3}, "nodes": {"spacing": 0.125},
             "method": {"name": "pd"}, "outputs": {"norms": ["nodal"], "vtu": False}}
    with pytest.raises(SceneError) as err:
        run_scene(scene_from_dict(scene))
    msg = str(err.value)
    assert msg.startswith("material.nu = 0.3 cannot be represented by bond-based peridynamics")
    assert "in 3D fixes Poisson's ratio at 1/4" in msg and 'method.model = "lps"' in msg


def test_block_scene_runs_and_reports_its_error():
    scene = {"problem": {"name": "block_3d_tension"}, "nodes": {"spacing": 1 / 12},
             "method": {"name": "pd", "model": "lps"}, "material": {"nu": 0.3},
             "outputs": {"norms": ["nodal"], "fields": ["u", "dilatation"], "vtu": False}}
    r = run_scene(scene_from_dict(scene))
    assert r["status"] == "ok", r.get("error")
    assert r["errors"]["nodal"] == pytest.approx(0.2252, abs=0.002)  # the volume-weighted error, equal volumes
    assert r["quantities"]["end_displacement"]["rel_error"] < 0.3


def test_3d_critical_stretch():
    _, system = block_system("bond", 0.25, 1 / 8)
    mat = system.material
    G0 = 1e-3
    s0 = mat.critical_stretch(G0)
    assert s0 == pytest.approx(math.sqrt(5 * G0 / (9 * mat.bulk3d * mat.delta)), rel=1e-14)
    # G0 = pi c s0^2 delta^5 / 10 (DESIGN.md)
    assert math.pi * mat.micromodulus * s0**2 * mat.delta**5 / 10 == pytest.approx(G0, rel=1e-12)


def _explicit_3d(**dynamics) -> dict:
    from meshverify.scene import scene_from_dict

    scene = {"name": "b3d", "problem": {"name": "block_3d_tension"}, "material": {"nu": 0.25},
             "nodes": {"kind": "grid", "spacing": 0.0625}, "method": {"name": "pd"},
             "effects": {"dynamics": dynamics}, "outputs": {"norms": []}}
    return run_scene(scene_from_dict(scene))


@pytest.mark.slow
def test_3d_explicit_energy_over_ten_thousand_steps_and_the_stability_monitor():
    # bond-based, dx = 1/16, suddenly loaded block; measured drift 1.83e-3 over 10,000 steps at 0.8 dt_crit
    ok = _explicit_3d(cfl=0.8, t_end=200.0)
    dt_crit = ok["dynamics"]["dt_critical"]
    record = _explicit_3d(dt=0.8 * dt_crit, t_end=10_000 * 0.8 * dt_crit)
    assert record["status"] == "ok" and record["dynamics"]["steps"] == 10_000
    assert record["dynamics"]["energy_drift"] < 5e-3
    bad = _explicit_3d(dt=1.5 * dt_crit, t_end=200 * 1.5 * dt_crit)
    assert bad["status"] == "failed" and "is 1.5 times the stable step" in bad["error"]
