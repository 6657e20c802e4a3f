"""Total-Lagrangian SPH with J2 plasticity (plane strain) and a rigid wall.

The split kernels reproduce the elastic sum; a homogeneous deformation of a particle block follows
the point kernel to round-off (corrected gradients differentiate linear fields exactly); a short
plane-strain copper bar impact at 227 m/s closes its energy and momentum balances; the method runs
the effects from a scene. About 20 s on a loaded machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.context import RunContext
from meshverify.dynamics import integrate
from meshverify.errors import SceneError
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict
from meshverify.solid.j2 import j2_update
from meshverify.solid.wall import RigidWall
from meshverify.sph import method as sph_method
from meshverify.sph import solid
from meshverify.sph.solid import TotalLagrangian

E, NU, RHO, SY, H = 117.0e9, 0.35, 8930.0, 0.4e9, 0.1e9  # copper of the Taylor bar (SI)
LAM, MU = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))


def _block(nx: int, ny: int, dx: float) -> tuple[np.ndarray, np.ndarray]:
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dx, indexing="ij")
    X = np.column_stack([gx.ravel(), gy.ravel()])
    return X, np.full(len(X), dx * dx)


def test_split_kernels_reproduce_the_elastic_sum():
    """Deformation gradient and force halves of ``_tl_forces`` give its F bit for bit and its f to
    round-off; the J2
    path at rest (no yield) linearises to the same forces (hypoelastic = SVK to first order)."""
    X, V = _block(7, 9, 1e-3)
    m = TotalLagrangian(X, V, RHO, LAM, MU, 1.3e-3)
    rng = np.random.default_rng(1)
    u = 1e-9 * rng.standard_normal(X.shape)
    f = m.forces(u, u, 0.0, 0.0).internal
    F3 = np.zeros((len(X), 3, 3))
    solid._tl_defgrad(m.indptr, m.cols, m.G, m.V, u, F3)
    assert np.array_equal(F3[:, :2, :2], m._F) and np.all(F3[:, 2, 2] == 1.0)
    P3 = np.zeros((len(X), 3, 3))
    P3[:, :2, :2] = m._P
    f2 = np.zeros_like(f)
    solid._tl_forces_from_P(m.indptr, m.cols, m.G, m.rev, m.sgn, m.V, P3, f2)
    assert np.max(np.abs(f - f2)) < 1e-13 * np.max(np.abs(f))  # the same sum, bracketed differently
    mp = TotalLagrangian(X, V, RHO, LAM, MU, 1.3e-3, plasticity=(np.inf, 0.0))
    fp = mp.forces(u, u, 0.0, 0.0).internal
    # strains ~1e-6: SVK and the one-step hypoelastic update differ at second order
    assert np.max(np.abs(fp - f)) < 1e-5 * np.max(np.abs(f))
    assert mp.critical_dt() == pytest.approx(m.critical_dt(), rel=1e-6)  # same linearisation at rest


def _rot2(theta: float) -> np.ndarray:
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def test_homogeneous_deformation_follows_the_point_kernel():
    """u = (F(t) - I) X on a 6 x 6 block with F = R(t) U(t) (30 % stretch, shear and 1 rad of spin,
    well into the plastic range): corrected gradients reproduce a linear field at every particle,
    boundary included, so each particle's stress, eps_p and dissipation equal those of the point
    kernel driven with the same F (measured 2e-13 sigma_y); a repeated call at the same time
    re-evaluates the step and leaves the state as it was."""
    X, V = _block(6, 6, 1e-3)
    m = TotalLagrangian(X, V, RHO, LAM, MU, 1.3e-3, plasticity=(SY, H))
    n_steps = 60
    F_pt = np.eye(3)[None].copy()
    sig_pt, ep_pt = np.zeros((1, 3, 3)), np.zeros(1)
    P_pt, D_pt = np.empty((1, 3, 3)), np.empty(1)
    dis_pt = 0.0
    m.forces(np.zeros_like(X), np.zeros_like(X), 0.0, 0.0)
    for k in range(1, n_steps + 1):
        s = k / n_steps
        F2 = _rot2(1.0 * s) @ np.array([[1 + 0.3 * s, 0.2 * s], [0.1 * s, 1 - 0.2 * s]])
        u = X @ (F2 - np.eye(2)).T
        res = m.forces(u, u, 1e-6 * k, 0.0)
        if k == n_steps // 2:
            again = m.forces(u, u, 1e-6 * k, 0.0)
            assert np.array_equal(res.internal, again.internal) and res.strain_energy == again.strain_energy
        F_new = np.eye(3)[None].copy()
        F_new[0, :2, :2] = F2
        j2_update(F_pt, F_new, sig_pt, ep_pt, E, NU, SY, H, P_pt, D_pt)
        F_pt = F_new
        dis_pt += D_pt[0]
    err = np.max(np.abs(m._sig_c - sig_pt)) / SY
    assert err < 1e-10, err
    assert np.max(np.abs(m.eps_p - ep_pt[0])) < 1e-12 and ep_pt[0] > 0.1
    assert np.allclose(m.dissipation, dis_pt, rtol=1e-10)
    energies = m.energies()
    assert energies["plastic_dissipation"] == pytest.approx(V.sum() * dis_pt, rel=1e-10)
    assert res.strain_energy == pytest.approx(energies["elastic"] + energies["plastic_dissipation"], rel=1e-14)
    with pytest.raises(ValueError, match="only moves forward"):
        m.forces(u, u, 1e-7, 0.0)


@pytest.fixture(scope="module")
def bar_impact():
    """Plane-strain copper bar 6.4 x 32.4 mm (8 x 40 particles, dx = 0.8 mm, h = 1.3 dx) at 227 m/s
    onto the frictionless rigid wall y = 0, 30 us, variable step 0.5 of the deformation-following
    stable step."""
    dx = 0.8e-3
    X, V = _block(8, 40, dx)
    wall = RigidWall([0.0, 0.0], [0.0, 1.0])
    m = TotalLagrangian(X, V, RHO, LAM, MU, 1.3 * dx, plasticity=(SY, H), wall=wall)
    v0 = np.zeros_like(X)
    v0[:, 1] = -227.0
    probes = {"elastic": lambda u, v, t: m.energies()["elastic"],
              "dissipation": lambda u, v, t: m.energies()["plastic_dissipation"]}
    traj = integrate(m, np.zeros_like(X), v0, 0.5 * m.critical_dt(), 30e-6, probes=probes, adapt=0.5)
    return m, traj, X, wall


def test_bar_impact_closes_its_energy_and_momentum_balance(bar_impact):
    m, traj, X, wall = bar_impact
    h = traj.history
    K0 = 0.5 * m.mass.sum() * 227.0**2
    assert np.isfinite(traj.u).all() and traj.t == pytest.approx(30e-6)
    # K + (elastic + dissipated) - W_contact is constant: measured drift 0.40 % of K0
    drift = np.max(np.abs(h["balance"] - h["balance"][0])) / K0
    assert drift < 0.01, drift
    assert np.allclose(h["strain"], h["elastic"] + h["dissipation"], rtol=1e-12)
    # at 30 us half the kinetic energy is plastic work (measured 52.5 %, elastic 0.34 %, contact
    # loss 3.2 %, kinetic 44.2 %)
    assert h["dissipation"][-1] > 0.4 * K0 and h["elastic"][-1] < 0.02 * K0
    contact_loss = -h["constraint_work"][-1]
    assert 0.0 < contact_loss < 0.1 * K0
    # momentum: internal forces are pairwise antisymmetric, so the wall's impulse is the only change
    p_now = float(np.sum(m.mass * traj.v[:, 1]))
    p0 = -227.0 * m.mass.sum()
    assert abs(p_now - p0 - wall.impulse) < 1e-10 * abs(p0)
    assert abs(float(np.sum(m.mass * traj.v[:, 0]))) < 1e-10 * abs(p0)
    y = X[:, 1] + traj.u[:, 1]
    assert y.min() >= -1e-15  # nothing behind the wall
    # the plastic zone is at the impact face
    face = X[:, 1] < 2e-3
    assert m.eps_p[face].mean() > 3 * m.eps_p[~face].mean() and m.eps_p.max() > 1.0  # measured 5.0x, 1.72


def test_bar_impact_shape_regression(bar_impact):
    """Regression guard (measured figures of this coarse run, not a verification): at 30 us the bar
    is 25.49 mm long (it stops near 21.23 mm at 80 us at this resolution), the face has spread from
    6.4 mm to 16.0 mm, the largest eps_p is 1.717."""
    m, traj, X, _ = bar_impact
    x = X + traj.u
    assert x[:, 1].max() * 1e3 == pytest.approx(25.49, abs=0.05)
    assert (x[:, 0].max() - x[:, 0].min()) * 1e3 == pytest.approx(16.0, abs=0.1)
    assert m.eps_p.max() == pytest.approx(1.717, abs=0.01)


def test_a_symmetry_plane_gives_the_full_bar():
    """Half bar x in [0, 6.4] mm with mirror particles in x = 0 against the full bar x in [-6.4, 6.4]
    mm computed as it is (the independent run): same neighbours and corrected gradients by symmetry,
    so the half matches the right half of the full bar to round-off (measured 1.6e-14 of the largest
    displacement after 10 us (500 steps) of impact, plastic flow and wall contact; eps_p 3.9e-14).
    Without the mirror the half bar's axis is a free surface: 77 % of the largest displacement off."""
    dx, v0 = 0.8e-3, 227.0
    half, Vh = _block(8, 40, dx)
    full, Vf = _block(16, 40, dx)
    full[:, 0] -= 8 * dx
    runs = []
    for X, V, mirror in ((half, Vh, 0.0), (full, Vf, None), (half, Vh, None)):
        m = TotalLagrangian(X, V, RHO, LAM, MU, 1.3 * dx, plasticity=(SY, H), wall=RigidWall([0.0, 0.0], [0.0, 1.0]),
                            mirror_x=mirror)
        v = np.zeros_like(X)
        v[:, 1] = -v0
        runs.append((m, integrate(m, np.zeros_like(X), v, 2e-8, 10e-6)))
    (mh, th), (mf, tf), (mn, tn) = runs
    right = mf.X[:, 0] > 0
    order = np.lexsort((mf.X[right, 1], mf.X[right, 0]))
    order_h = np.lexsort((mh.X[:, 1], mh.X[:, 0]))
    uf, uh = tf.u[right][order], th.u[order_h]
    scale = np.max(np.abs(uf))
    err = np.max(np.abs(uf - uh)) / scale
    assert err < 1e-9, err
    assert np.max(np.abs(mf.eps_p[right][order] - mh.eps_p[order_h])) < 1e-9 * mh.eps_p.max()
    # energies are those of one half
    assert th.history["strain"][-1] == pytest.approx(0.5 * tf.history["strain"][-1], rel=1e-9)
    free = np.max(np.abs(tn.u[order_h] - uh)) / scale
    assert free > 0.01, free  # the mirror matters


def _plate_scene(periods: float = 0.25, **effects) -> dict:
    return {"name": "plate", "problem": {"name": "oscillating_plate", "periods": periods},
            "nodes": {"kind": "grid", "spacing": 0.005},
            "method": {"name": "sph"},
            "effects": {"dynamics": {"cfl": 0.8}, **effects}}


def test_the_method_runs_plasticity_from_the_scene():
    """Oscillating plate (plane strain) with a yield stress below its bending stress: the clamp
    yields, the dissipation enters the energy balance (closes within 1 %), eps_p is a field."""
    scene = scene_from_dict(_plate_scene(plasticity={"yield_stress": 2.0e3, "hardening": 2.0e4}))
    record = run_scene(scene)
    assert record["status"] == "ok", record.get("error")
    assert "plasticity" in record["effects"]
    h = {k: np.asarray(v) for k, v in record["history"].items()}
    scale = np.max(h["kinetic"] + h["strain"])
    drift = np.max(np.abs(h["balance"] - h["balance"][0])) / scale
    assert drift < 0.01, drift
    assert h["plastic_dissipation"][-1] > 0.01 * scale
    assert np.allclose(h["strain"], h["elastic_energy"] + h["plastic_dissipation"], rtol=1e-12)
    ctx = RunContext(scene=scene, problem=scene.build_problem(), nodes=None)
    sol = sph_method.solve(ctx)
    eps_p = sol.fields["eps_p"]
    assert eps_p.max() > 0 and np.isfinite(eps_p).all() and len(eps_p) == len(sol.values)
    assert np.all(sol.fields["plastic_dissipation"] >= 0)


@pytest.mark.parametrize("change, text", [
    ({"material": {"plane": "stress"}}, "plane strain"),
    ({"method": {"name": "sph", "formulation": "updated_lagrangian"}}, "total_lagrangian"),
])
def test_plasticity_needs_plane_strain_and_the_total_lagrangian_form(change, text):
    scene = {**_plate_scene(plasticity={"yield_stress": 2.0e3}), **change}
    with pytest.raises(SceneError, match=text):
        run_scene(scene_from_dict(scene))


def test_the_method_runs_a_rigid_wall_from_the_scene():
    """The plate swings up into a wall 1 mm above its top face: the wall stops the tip (it acts on
    the particle centres at dx/2 from the plane), takes energy that the balance books (closes within
    1 %), and says when it acted. The plate stays elastic (a yield stress 100x above its stresses:
    the hypoelastic J2 path, whose compiled loop runs without a parallel region at this size)."""
    wall = {"point": [0.0, 0.011], "normal": [0.0, -1.0]}
    scene = _plate_scene(0.12, contact=wall, plasticity={"yield_stress": 1e6})  # contact from t = 0.009 on
    scene["effects"]["dynamics"]["cfl"] = 0.4  # measured drift 0.40 % (1.55 % at cfl 0.8: second order in dt)
    record = run_scene(scene_from_dict({**scene, "outputs": {"norms": []}}))
    assert "contact" in record["effects"] and record["effect_timings"]["contact"] > 0
    h = {k: np.asarray(v) for k, v in record["history"].items()}
    scale = np.max(h["kinetic"] + h["strain"])
    drift = np.max(np.abs(h["balance"] - h["balance"][0])) / scale
    assert drift < 0.01, drift
    contact = record["dynamics"]["contact"]
    assert contact["impulse"] > 0 and contact["contact_loss"] > 0 and contact["t_first"] < record["dynamics"]["t_end"]
    # the mid-line tip particle rises the 1 mm gap plus the squeeze of the half thickness (measured
    # 1.04 mm); without the wall it passes 3 mm by the end
    assert 0.9e-3 < h["tip_uy"].max() < 1.1e-3
    assert h["plastic_dissipation"][-1] == 0.0


def test_plane_strain_taylor_bar_without_plasticity_rebounds():
    """The plane-strain Taylor bar scene (half plate mirrored in x = 0) at 10 m/s without the
    plasticity effect: elastic (hypoelastic in the mirrored loop, no plastic effect timed); the
    contact lasts 2 L0 / c, c = sqrt(E / ((1 - nu^2) rho)) the plane-strain bar speed (16.77 us;
    measured 16.96 us), after which the bar flies off (mean velocity +0.90 v0 at 25 us); balance
    measured 0.79 % (the wall's loss, 2.8 % of the kinetic energy, counted)."""
    scene = {"name": "tb", "problem": {"name": "taylor_bar", "axisymmetric": False, "v0": 10.0},
             "nodes": {"kind": "grid", "spacing": 0.8e-3}, "method": {"name": "sph"},
             "effects": {"dynamics": {"cfl": 0.5, "t_end": 25e-6},
                         "contact": {"point": [0.0, 0.0], "normal": [0.0, 1.0]}},
             "outputs": {"norms": []}}
    record = run_scene(scene_from_dict(scene))
    assert record["status"] == "ok", record.get("error")
    assert "plasticity" not in record["effects"] and "plasticity" not in record["effect_timings"]
    h = {k: np.asarray(v) for k, v in record["history"].items()}
    scale = np.max(h["kinetic"] + h["strain"])
    assert np.max(np.abs(h["balance"] - h["balance"][0])) / scale < 0.01
    c_ps = np.sqrt(117e9 / ((1 - 0.35**2) * 8930.0))
    assert record["dynamics"]["contact"]["t_last"] == pytest.approx(2 * 32.4e-3 / c_ps, rel=0.03)
    ctx = RunContext(scene=scene_from_dict(scene), problem=scene_from_dict(scene).build_problem(), nodes=None)
    sol = sph_method.solve(ctx)
    vy = sol.fields["velocity"][:, 1]
    vol = sol.fields["volume"]
    assert np.sum(vol * vy) / vol.sum() > 0.8 * 10.0  # moving away from the wall
    assert "eps_p" not in sol.fields
