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


@pytest.mark.parametrize("integration", ["dni", "scni", "gauss"])
def test_only_rigid_zero_modes_on_a_free_square(mode_results, integration):
    for n in (11, 21, 41):
        r = mode_results[integration, n]
        assert (r["n_zero"], r["n_rigid"], r["n_spurious"]) == (3, 3, 0)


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


def test_gauss_stays_stable_and_only_dni_over_stiffens(mode_results):
    for n in (11, 21, 41):
        assert mode_results["gauss", n]["energy_ratio_min"] > 0.9
        # SCNI's smoothed strain is a cell average: it cannot carry more energy than the exact
        # strain; 1e-4 covers the reference rule's own integration error (Gauss 6 on h/2 cells)
        assert mode_results["scni", n]["energy_ratio_max"] < 1.0 + 1e-4
        assert mode_results["dni", n]["energy_ratio_max"] > 2.0
