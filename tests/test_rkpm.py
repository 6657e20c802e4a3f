"""RKPM: patch tests per integration, convergence against exact solutions, engineering targets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshverify.patch import patch_cases, run_patch_suite
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict

RANDOM = {"kind": "random", "spacing": 0.1, "seed": 1}


@pytest.fixture(scope="module")
def linear_patch_rows():
    cases = [c for c in patch_cases(quadratic=False, gauss_orders=(2, 4, 6)) if not c["method"].get("offset")]
    return run_patch_suite([RANDOM], cases)


def _row(rows, integration, order=None):
    return next(r for r in rows if r["integration"] == integration and r["order"] == order)


def test_linear_patch_on_random_nodes(linear_patch_rows):
    rows = linear_patch_rows
    assert _row(rows, "P1", 1)["passed"] and _row(rows, "P1", 1)["l2_error"] < 1e-10
    scni = _row(rows, "scni")
    assert scni["passed"] and scni["max_error"] < 1e-10 and scni["l2_error"] < 1e-10
    dni = _row(rows, "dni")
    assert not dni["passed"] and dni["max_error"] > 1e-6
    gauss = [_row(rows, "gauss", o)["l2_error"] for o in (2, 4, 6)]
    # integration error of circular supports on square cells: falls with order, never exact
    assert gauss[0] > gauss[1] > gauss[2] > 1e-7
    assert gauss[2] < 2e-3


def test_patch_command_json_matches_run(cli, tmp_path, write_scene):
    code, out, _ = cli("patch", "--nodes", "random", "--spacing", "0.1", "--linear-only", "--json")
    assert code == 0
    rows = json.loads(out)
    assert {"method", "integration", "order", "nodes", "max_error", "l2_error", "passed"} <= set(rows[0])
    scni = next(r for r in rows if r["integration"] == "scni")
    scene = {"problem": {"name": "patch_linear"}, "nodes": RANDOM,
             "method": {"name": "rkpm", "integration": "scni", "support": 2.0}}
    record = run_scene(scene_from_dict(scene))
    assert record["errors"]["l2"] == pytest.approx(scni["l2_error"], rel=1e-6, abs=1e-15)


@pytest.fixture(scope="module")
def mode_results():
    from meshverify.modes import analyse_modes

    out = {}
    for integration, extra in (("dni", {}), ("scni", {}), ("gauss", {"order": 4})):
        for n in (11, 21, 41):
            scene = scene_from_dict({
                "problem": {"name": "free_square"},
                "nodes": {"kind": "grid", "spacing": 1.0 / (n - 1)},
                "method": {"name": "rkpm", "integration": integration, "support": 2.0, **extra},
            })
            out[integration, n] = analyse_modes(scene, k=4)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("integration", ["dni", "scni", "gauss"])
def test_only_rigid_zero_modes_on_a_free_square(mode_results, integration):
    for n in (11, 21, 41):
        r = mode_results[integration, n]
        assert (r["n_zero"], r["n_rigid"], r["n_spurious"]) == (3, 3, 0)


@pytest.mark.slow  # the 41 x 41 free square's modes: 13 s of setup
@pytest.mark.parametrize("integration", ["dni", "scni"])
def test_nodal_integration_stability_ratio_falls_like_h_squared(mode_results, integration):
    hs = np.array([1 / 10, 1 / 20, 1 / 40])
    r = np.array([mode_results[integration, n]["energy_ratio_min"] for n in (11, 21, 41)])
    slope = np.polyfit(np.log(hs), np.log(r), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.15)
    # the independent implementation's figures: DNI 0.131 / 0.035 / 0.0089, SCNI 0.099 / 0.027 / 0.0067
    expected = {"dni": [0.131, 0.035, 0.0089], "scni": [0.099, 0.027, 0.0067]}[integration]
    assert np.allclose(r, expected, rtol=0.05)
    # the lowest mode is a saw-tooth pattern: nearly all its power above half the Nyquist wave number
    assert mode_results[integration, 41]["oscillation_share"][0] > 0.9


@pytest.mark.slow  # the 41 x 41 free square's modes: 13 s of setup
def test_gauss_stays_stable_and_only_dni_over_stiffens(mode_results):
    for n in (11, 21, 41):
        assert mode_results["gauss", n]["energy_ratio_min"] > 0.9
        # SCNI's smoothed strain is a cell average: it cannot carry more energy than the exact
        # strain; 1e-4 covers the reference rule's own integration error (Gauss 6 on h/2 cells)
        assert mode_results["scni", n]["energy_ratio_max"] < 1.0 + 1e-4
        assert mode_results["dni", n]["energy_ratio_max"] > 2.0


def _errors(problem, hs, integration, basis=1, **options):
    out = []
    for h in hs:
        scene = scene_from_dict({
            "problem": {"name": problem},
            "nodes": {"kind": "perturbed", "spacing": h, "jitter": 0.2, "seed": 1},
            "method": {"name": "rkpm", "integration": integration, "basis": basis, "support": basis + 1.0, **options},
            "outputs": {"norms": ["l2", "h1"], "vtu": False},
        })
        record = run_scene(scene)
        assert record["status"] == "ok", record.get("error")
        out.append([record["errors"]["l2"], record["errors"]["h1"]])
    return np.array(out)


def _slopes(hs, errors):
    """Fitted log-log slopes over the three finest levels, (l2, h1)."""
    return [np.polyfit(np.log(hs[-3:]), np.log(errors[-3:, j]), 1)[0] for j in (0, 1)]


POISSON_H = [0.1, 0.05, 0.025, 0.0125]


@pytest.mark.slow
@pytest.mark.parametrize("integration,options", [("scni", {}), ("gauss", {"order": 4}), ("mscni", {})])
def test_linear_basis_rates_on_perturbed_nodes_poisson(integration, options):
    l2, h1 = _slopes(POISSON_H, _errors("poisson_nonsym", POISSON_H, integration, **options))
    assert l2 == pytest.approx(2.0, abs=0.2) and h1 == pytest.approx(1.0, abs=0.2)


@pytest.mark.slow
def test_dni_loses_convergence_on_perturbed_nodes():
    dni = _errors("poisson_nonsym", POISSON_H, "dni")
    scni = _errors("poisson_nonsym", POISSON_H, "scni")
    l2, h1 = _slopes(POISSON_H, dni)
    # measured: DNI's errors stagnate (slopes about 0) at 1.9e-2 (L2) and 0.28 (H1), 250x and 30x SCNI's
    assert l2 < 0.5 and h1 < 0.5
    assert dni[-1, 0] > 50 * scni[-1, 0] and dni[-1, 1] > 10 * scni[-1, 1]


@pytest.mark.slow
def test_linear_basis_rates_timoshenko():
    hs = [2.0, 1.0, 0.5, 0.25]
    l2, h1 = _slopes(hs, _errors("timoshenko_beam", hs, "scni"))
    assert l2 == pytest.approx(2.0, abs=0.2) and h1 == pytest.approx(1.0, abs=0.2)
    hs = [4.0, 2.0, 1.0, 0.5]
    l2, h1 = _slopes(hs, _errors("timoshenko_beam", hs, "gauss", order=4))
    assert l2 == pytest.approx(2.0, abs=0.2) and h1 == pytest.approx(1.0, abs=0.2)


@pytest.mark.slow
def test_quadratic_basis_rates_with_gauss():
    hs = [4.0, 2.0, 1.0, 0.5]
    l2, h1 = _slopes(hs, _errors("timoshenko_beam", hs, "gauss", basis=2, order=5))
    assert l2 == pytest.approx(3.0, abs=0.3) and h1 == pytest.approx(2.0, abs=0.3)
    hs = [0.2, 0.1, 0.05, 0.025]
    l2, h1 = _slopes(hs, _errors("poisson_nonsym", hs, "gauss", basis=2, order=8))
    assert l2 == pytest.approx(3.0, abs=0.3) and h1 == pytest.approx(2.0, abs=0.3)


@pytest.mark.slow
def test_kirsch_hoop_stress_and_timoshenko_tip_with_scni():
    kirsch = run_scene(scene_from_dict({
        "problem": {"name": "plate_with_hole"}, "nodes": {"kind": "grid", "spacing": 0.25},
        "method": {"name": "rkpm", "integration": "scni"}}))
    assert kirsch["quantities"]["hoop_stress_max"]["rel_error"] < 0.05
    beam = run_scene(scene_from_dict({
        "problem": {"name": "timoshenko_beam"}, "nodes": {"kind": "grid", "spacing": 1.0},
        "method": {"name": "rkpm", "integration": "scni"}}))
    assert beam["quantities"]["tip_deflection"]["rel_error"] < 0.01


@pytest.mark.slow
def test_mscni_stability_ratio_stays_bounded():
    from meshverify.modes import analyse_modes

    ratios = []
    for n in (11, 21, 41):
        scene = scene_from_dict({"problem": {"name": "free_square"}, "nodes": {"kind": "grid", "spacing": 1 / (n - 1)},
                                 "method": {"name": "rkpm", "integration": "mscni", "stabilization": 1.0}})
        r = analyse_modes(scene, k=4)
        assert r["n_spurious"] == 0 and r["energy_ratio_max"] < 1 + 1e-4
        ratios.append(r["energy_ratio_min"])
    # measured 0.62, 0.59, 0.58: bounded away from zero, where SCNI falls to 0.0067
    assert min(ratios) > 0.5
    assert np.polyfit(np.log([1 / 10, 1 / 20, 1 / 40]), np.log(ratios), 1)[0] < 0.1


def test_modes_command_json_gives_the_same_numbers(cli, write_scene, mode_results):
    scene = {"problem": {"name": "free_square"}, "nodes": {"kind": "grid", "spacing": 0.1},
             "method": {"name": "rkpm", "integration": "scni", "support": 2.0}}
    code, out, _ = cli("modes", write_scene(scene), "--json", "--k", "4")
    assert code == 0
    data = json.loads(out)
    assert {"n_zero", "n_rigid", "n_spurious", "eigenvalues", "energy_ratio_min", "energy_ratio_max",
            "energy_ratios"} <= set(data)
    assert data["energy_ratio_min"] == pytest.approx(mode_results["scni", 11]["energy_ratio_min"], rel=1e-6)
    assert data["n_spurious"] == 0


def test_too_small_support_fails_the_run_with_a_diagnosis(cli, write_scene, tmp_path):
    scene = {"problem": {"name": "poisson_sine"}, "nodes": {"kind": "grid", "spacing": 0.1},
             "method": {"name": "rkpm", "integration": "scni", "basis": 2, "support": 1.2}}
    code, out, _ = cli("run", write_scene(scene), "--out", tmp_path / "o")
    assert code == 1
    assert "RK moment matrix is singular or badly conditioned at point" in out
    assert "it works at every point with supports scaled by" in out
    record = json.loads((tmp_path / "o" / "result.json").read_text())
    assert record["status"] == "failed" and "neighbours within the support" in record["error"]
    assert not (tmp_path / "o" / "fields.vtu").exists()


def test_patch_on_a_users_mesh_file(tmp_path):
    """Nodes read from a mesh file (meshio): SCNI and FEM (on the file's triangles) pass the patch test."""
    import meshio
    from scipy.spatial import Delaunay

    from meshverify.geometry import QuadDomain
    from meshverify.nodes import make_nodes

    pts = make_nodes(QuadDomain.box(0, 1, 0, 1), "random", 0.1, seed=7).points
    path = tmp_path / "user.msh"
    meshio.write(path, meshio.Mesh(np.column_stack([pts, np.zeros(len(pts))]), [("triangle", Delaunay(pts).simplices)]))
    # support 2.1: at 2 the random layout leaves a hole, (0.529, 0.404) within reach of 2 nodes only,
    # where u_h is undefined; the norm rule's 8 x 9 points per cell find it (the error names the point and
    # "supports scaled by 1.05")
    for method in ({"name": "rkpm", "integration": "scni", "support": 2.1}, {"name": "fem", "element": "P1"}):
        record = run_scene(scene_from_dict({"problem": {"name": "patch_linear"},
                                            "nodes": {"kind": "file", "file": str(path)}, "method": method}))
        assert record["status"] == "ok" and record["n_nodes"] == len(pts)
        assert record["errors"]["l2"] < 1e-10 and record["errors"]["max_abs"] < 1e-10
