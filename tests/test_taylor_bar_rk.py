"""The Taylor bar with explicit RKPM (issue 14): copper, L0 = 32.4 mm, R0 = 3.2 mm, 227 m/s onto a
frictionless rigid wall, J2 with linear hardening (0.4 GPa, 0.1 GPa), 80 us, axisymmetric, on the
5 x 50 grid (6 x 51 nodes) of the FEM reference.

Reference figures (issue 14, an independent axisymmetric mean-dilatation Q4 code): L_f 21.470 /
21.466 / 21.462 mm at 5x50 / 10x100 / 20x200 (Richardson 21.46), R_f 7.226 / 7.318 / 7.353
(Richardson about 7.37), block-averaged plastic strain 3.25 / 3.38 / 3.43, plastic dissipation
99.49 % of 239.81 J at 20x200.

Runs in about 40 s (five 5 x 50 runs of about 9000 steps each)."""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.rk.explicit import bar_impact_rk

PLASTIC = {"yield_stress": 0.4e9, "hardening": 0.1e9}
WALL = {"point": [0.0, 0.0], "normal": [0.0, 1.0], "lift_off": True}
L_REF, R_REF = 21.46e-3, 7.37e-3  # Richardson values of the reference (m)

_RUNS: dict = {}


def run(integration: str, jitter: float = 0.0, **opts):
    key = (integration, jitter, tuple(sorted(opts.items())))
    if key not in _RUNS:
        _RUNS[key] = bar_impact_rk(n_r=5, plasticity=PLASTIC, contact=WALL, jitter=jitter, seed=1,
                                   opts={"integration": integration, **opts})
    return _RUNS[key]


@pytest.mark.slow
def test_scni_final_shape_and_energy():
    """SCNI, 5 x 50: measured L_f 21.486 mm (+0.12 % of 21.46), R_f 7.331 mm (-0.5 % of 7.37; the
    FEM reference itself has 7.226 at 5 x 50), block eps_p 2.91 (FEM 3.25 at this level; the value
    at a corner converges slowly for both), plastic dissipation 98.4 %, contact loss 1.36 %, elastic
    0.23 %, kinetic 0.04 %; energy balance (kinetic + internal work + contact loss = 1/2 m v0^2)
    closed to 3e-5. Tolerances: the issue's 1 % / 3 % on L_f / R_f, 1 % on the balance."""
    r = run("scni")
    assert abs(r["L_f"] / L_REF - 1) < 0.01
    assert abs(r["R_f"] / R_REF - 1) < 0.03
    e, e0 = r["energies"], r["energy0"]
    assert abs(e0 / 239.81 - 1) < 1e-3  # 1/2 m v0^2 with m = rho pi R0^2 L0 (nodal-volume mass)
    assert abs((e["kinetic"] + e["work"] + e["contact_loss"]) / e0 - 1) < 0.01
    assert e["plastic"] / e0 > 0.97 and e["kinetic"] / e0 < 0.01
    assert 2.5 < r["eps_p_block"] < 3.5
    assert r["trajectory"].energy_drift < 0.01


@pytest.mark.slow
def test_dni_final_shape():
    """DNI, 5 x 50 regular grid: measured L_f 21.519 mm (+0.3 %), R_f 7.304 mm (-0.9 %)."""
    r = run("dni")
    assert abs(r["L_f"] / L_REF - 1) < 0.01
    assert abs(r["R_f"] / R_REF - 1) < 0.03


@pytest.mark.slow
def test_mscni_final_shape_and_indicator():
    """MSCNI with the scene's alpha = 0.01, 5 x 50: measured L_f 21.550 mm (+0.4 %), R_f 7.026 mm
    (-4.7 % of 7.37; 10 x 100: 21.488 / 7.247 mm, +0.1 % / -1.7 %: converging to within the issue's
    1 % / 3 %), indicator 3.34e-3 = 0.70 x SCNI's; the stabilisation stores 1.9 % of E0 as elastic
    energy (SCNI: 0.23 %). With alpha = 1 (the static default) the linear elastic stabilisation
    resists the plastic flow: L_f 20.69 mm, R_f 5.16 mm (-30 %). Tolerances: 1 %, 6 %, 0.8 x."""
    r = run("mscni", stabilization=0.01)
    assert abs(r["L_f"] / L_REF - 1) < 0.01
    assert abs(r["R_f"] / R_REF - 1) < 0.06
    assert r["indicator"] < 0.8 * run("scni")["indicator"]
    e = r["energies"]
    assert abs((e["kinetic"] + e["work"] + e["contact_loss"]) / r["energy0"] - 1) < 0.01


@pytest.mark.slow
def test_spurious_mode_indicator_dni_against_scni():
    """Spurious-mode indicator ||d - S d|| / ||d|| (S: the RK functions at the nodes).

    On the regular 6 x 51 grid DNI is as smooth as SCNI here (measured 3.75e-3 against 4.77e-3;
    10 x 100: 1.30e-3 against 1.82e-3): the symmetric impact on a symmetric grid does not excite
    DNI's near-free checkerboard modes (whose stability ratio r_min is no lower than SCNI's, see
    test_rk_explicit). On interior nodes perturbed by 0.2 h (seed 1) DNI's indicator is 1.78x SCNI's
    (1.37e-2 against 7.72e-3), DNI's R_f drops by 0.9 % (7.242 mm) while SCNI's moves by 0.1 %
    (7.340 mm). The gap grows under refinement: perturbed 10 x 100, DNI 2.51e-2 against SCNI 3.28e-3
    (7.6x), DNI's L_f 21.171 mm (-1.3 %) and R_f 7.190 mm against SCNI's 21.460 / 7.378 mm, the
    interior nodes of the DNI bar visibly scrambled. Asserted: the perturbed 5 x 50 ratio > 1.4; the
    regular-grid ratio < 1.2 is a regression guard on the measured figure (it says DNI is not worse
    there), not a law."""
    regular = run("dni")["indicator"] / run("scni")["indicator"]
    dni_p, scni_p = run("dni", 0.2), run("scni", 0.2)
    assert dni_p["indicator"] > 1.4 * scni_p["indicator"]
    assert regular < 1.2
    assert abs(scni_p["R_f"] / run("scni")["R_f"] - 1) < 0.005
    assert abs(scni_p["L_f"] / L_REF - 1) < 0.01


# ---- the scene path: the shipped scene files through meshverify's loader and runner ---------------
def _scene_run(path: str, drop: tuple[str, ...] = (), t_end: float | None = None) -> dict:
    """run_scene on the shipped scene file, with the effects in ``drop`` removed and t_end set."""
    import tomllib
    from pathlib import Path

    from meshverify.loader import scene_from_dict
    from meshverify.run import run_scene

    data = tomllib.loads((Path(__file__).parent.parent / path).read_text())
    data["effects"] = {k: v for k, v in data["effects"].items() if k not in drop}
    if t_end is not None:
        data["effects"]["dynamics"]["t_end"] = t_end
    return run_scene(scene_from_dict(data, source=path))


@pytest.mark.slow
def test_scene_scni_quantities():
    """scenes/taylor_bar/rkpm_scni.toml (6 x 52 nodes): measured final_length 21.486 mm (+0.12 % of
    21.46), mushroom_radius 7.333 mm (-0.5 % of 7.37), energy balance 3.3e-5 of E0; the plasticity and
    contact effects are timed apart from the dynamics."""
    rec = _scene_run("scenes/taylor_bar/rkpm_scni.toml")
    assert rec["status"] == "ok", rec.get("error")
    q = rec["quantities"]
    assert q["final_length"]["rel_error"] < 0.01
    assert q["mushroom_radius"]["rel_error"] < 0.03
    assert abs(q["energy_balance"]["value"]) < 0.01
    assert rec["effects"] == ["contact", "dynamics", "plasticity"]
    assert all(rec["effect_timings"][k] > 0 for k in rec["effects"])


def test_scene_effects_switch_off():
    """The same scene without plasticity rebounds elastically (no plastic strain, the bar flies back by
    25 us: contact lasts about 2 L0 / c0 = 17.9 us); without contact the bar flies on rigidly (no wall
    time in the effects, no strain, no wall quantities)."""
    rec = _scene_run("scenes/taylor_bar/rkpm_scni.toml", drop=("plasticity",), t_end=25e-6)
    assert rec["status"] == "ok", rec.get("error")
    assert "plasticity" not in rec["effects"]
    dyn = rec["dynamics"]
    assert dyn["energies"]["plastic"] == 0.0 and dyn["eps_p_max"] == 0.0
    assert np.mean(rec["history"]["kinetic"][-5:]) > 0.8 * dyn["energies"]["initial_kinetic"]  # rebound
    rec = _scene_run("scenes/taylor_bar/rkpm_scni.toml", drop=("contact",), t_end=10e-6)
    assert rec["status"] == "ok", rec.get("error")
    assert "contact" not in rec["effects"] and "final_length" not in rec["quantities"]
    dyn = rec["dynamics"]
    assert dyn["eps_p_max"] == 0.0
    np.testing.assert_allclose(rec["history"]["kinetic"], dyn["energies"]["initial_kinetic"], rtol=1e-9)


PLANE = {"name": "tb", "problem": {"name": "taylor_bar", "axisymmetric": False},
         "nodes": {"kind": "grid", "spacing": 0.64e-3},
         "effects": {"dynamics": {"cfl": 0.9}, "plasticity": PLASTIC,
                     "contact": {"point": [0.0, 0.0], "normal": [0.0, 1.0]}},
         "outputs": {"norms": [], "vtu": False}}


@pytest.fixture(scope="module")
def plane_strain():
    """The plane-strain half plate (5 x 50) with FEM Q4, SPH-TL and RKPM SCNI."""
    from meshverify.loader import scene_from_dict
    from meshverify.run import run_scene

    out = {}
    for label, method in (("fem", {"name": "fem", "element": "Q1"}), ("sph", {"name": "sph"}),
                          ("scni", {"name": "rkpm", "integration": "scni"})):
        rec = run_scene(scene_from_dict({**PLANE, "method": method}))
        assert rec["status"] == "ok", rec.get("error")
        out[label] = {k: v["value"] for k, v in rec["quantities"].items()}
    return out


@pytest.mark.slow
def test_plane_strain_scni_holds_the_symmetry_line(plane_strain):
    """Every method solves the same half plate x in [0, R0] of a plate 2 R0 wide (u_x = 0 on x = 0:
    FEM u_x, SPH mirror particles, RKPM d_x). Without RKPM's line the half plate was a free plate of
    width R0 spreading to both sides: measured mushroom radius 9.46 mm against FEM's 13.01 at 5 x 50
    (eps_p_block 1.24 against 3.02); with it 13.14 mm."""
    fem, scni = plane_strain["fem"], plane_strain["scni"]
    assert abs(scni["mushroom_radius"] / fem["mushroom_radius"] - 1) < 0.03
    assert abs(scni["final_length"] / fem["final_length"] - 1) < 0.01
    assert abs(scni["eps_p_block"] / fem["eps_p_block"] - 1) < 0.15


def test_plane_strain_sph_length_within_2_percent_of_fem(plane_strain):
    """Issue 14: SPH-TL with plasticity and the wall, L_f within 2 % of the FEM reference. Measured:
    +1.6 % at 5 x 50 (here), +0.08 % at 10 x 100 (reports/taylor_bar_plane_strain has every level)."""
    fem, sph = plane_strain["fem"], plane_strain["sph"]
    assert abs(sph["final_length"] / fem["final_length"] - 1) < 0.02
    assert abs(sph["mushroom_radius"] / fem["mushroom_radius"] - 1) < 0.05
