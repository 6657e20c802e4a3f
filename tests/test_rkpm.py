"""RKPM: patch tests per integration, convergence against exact solutions, engineering targets."""

from __future__ import annotations

import json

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
