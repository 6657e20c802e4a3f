"""Outputs of the particle methods that run.py writes: the damage map of fracture runs, the
benchmark commands' tables."""

from __future__ import annotations

import json

import pytest

from meshverify.run import run_scene
from meshverify.scene import scene_from_dict


def _crack(fracture: bool) -> dict:
    scene = {"name": "crack", "problem": {"name": "plate_center_crack", "G0": 1e-5},
             "nodes": {"kind": "grid", "spacing": 0.04}, "method": {"name": "pd"},
             "outputs": {"norms": [], "fields": ["u", "damage"]}}
    if fracture:
        scene["effects"] = {"fracture": {"G0": 1e-5}}
    return scene


def test_a_damage_map_is_drawn_for_fracture_runs_only(tmp_path):
    record = run_scene(scene_from_dict(_crack(True)), tmp_path / "f")
    assert record["status"] == "ok" and record["effects"] == ["fracture"]
    assert (tmp_path / "f" / "damage.png").stat().st_size > 5000
    record = run_scene(scene_from_dict(_crack(False)), tmp_path / "s")
    assert record["status"] == "ok" and record["effects"] == []
    assert not (tmp_path / "s" / "damage.png").exists()


def test_pd_bench_command_prints_numba_and_numpy_rates(cli, tmp_path):
    code, out, err = cli("bench", "--suite", "pd", "--sizes", "2e4", "--out", tmp_path)
    assert code == 0, err
    rows = json.loads((tmp_path / "bench_pd.json").read_text())
    assert len(rows) == 1 and rows[0]["bonds"] == pytest.approx(2e4, rel=0.3)
    assert "numpy" in out


def test_sph_bench_command_reports_particle_steps(cli, tmp_path):
    code, out, err = cli("bench", "--suite", "sph", "--sizes", "300", "--steps", "50", "--out", tmp_path)
    assert code == 0, err
    (row,) = json.loads((tmp_path / "bench_sph.json").read_text())
    # k = 5 particles through the thickness: 10 k^2 body particles and 3 k clamped ones
    assert row["k"] == 5 and row["n_particles"] == 265 and row["steps"] == 50 and row["status"] == "ok"
    assert row["particle_steps_per_s"] > 0 and "particle-steps" not in out.splitlines()[0]


@pytest.mark.slow
def test_explicit_bench_reports_node_steps_for_every_method(cli, tmp_path):
    """`meshverify bench --suite explicit` (issue 14): node-steps per second of explicit RKPM, the FEM
    reference and SPH-TL on the Taylor bar in one run; each row's rate is its own nodes x steps over
    its own stepping seconds, and SCNI's ratio to itself is 1."""
    code, out, err = cli("bench", "--suite", "explicit", "--sizes", "400", "--integrations", "scni",
                         "--t-end", "0.5e-6", "--out", tmp_path)
    assert code == 0, err
    rows = {r["label"]: r for r in json.loads((tmp_path / "bench_explicit.json").read_text())}
    assert set(rows) == {"rkpm-scni", "fem-Q1", "sph-tl (plane)"}
    for r in rows.values():
        assert r["status"] == "ok" and r["steps"] > 0
        assert r["node_steps_per_s"] == pytest.approx(r["n_nodes"] * r["steps"] / r["stepping_s"])
    assert rows["rkpm-scni"]["vs_scni"] == pytest.approx(1.0)
    assert "node-steps/s" in out
