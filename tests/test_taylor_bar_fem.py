"""The Taylor bar with the explicit FEM reference, through the shipped scene (5 x 50 mean-dilatation Q4).

The full 80 us run (about 10^4 variable steps: 12 s on a free core, up to a minute on a loaded
machine) is compared with the independent axisymmetric FEM code's figures on the same mesh
(issue 14: L_f 21.470 mm, R_f 7.226 mm, block strain 3.25), and its energy budget must close.
The 10 x 100 and 20 x 200 levels are measured by the study, not here.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import to_toml

from meshverify.problems.taylor_bar import REFERENCE
from meshverify.run import run_scene
from meshverify.scene import load_scene

pytest.importorskip("fem_reference.explicit")

SCENE = Path(__file__).parent.parent / "scenes" / "taylor_bar" / "fem.toml"


def _run(tmp_path_factory, change=None) -> dict:
    data = tomllib.loads(SCENE.read_text())
    data = copy.deepcopy(data)
    if change:
        change(data)
    path = tmp_path_factory.mktemp("tb") / "scene.toml"
    path.write_text(to_toml(data))
    return run_scene(load_scene(path))


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    return _run(tmp_path_factory)


@pytest.mark.slow
def test_shipped_scene_matches_the_independent_fem_on_the_same_mesh(record):
    assert record["status"] == "ok", record.get("error")
    q = record["quantities"]
    level = 0  # 5 x 50
    # measured 21.476 mm, 7.2226 mm, 3.249 against 21.470, 7.226, 3.25
    assert abs(q["final_length"]["value"] / REFERENCE["final_length"]["levels"][level] - 1) < 0.003
    assert abs(q["mushroom_radius"]["value"] / REFERENCE["mushroom_radius"]["levels"][level] - 1) < 0.01
    assert abs(q["eps_p_block"]["value"] / REFERENCE["eps_p_block"]["levels"][level] - 1) < 0.02
    assert record["dynamics"]["n_r"] == 5 and record["dynamics"]["n_z"] == 50


def test_regression_guard_on_the_measured_5x50_length(record):
    """Regression guard (a measured figure, not theory): L_f = 21.476 mm, R_f = 7.2226 mm on 5 x 50."""
    q = record["quantities"]
    assert abs(q["final_length"]["value"] - 21.476e-3) < 0.01e-3
    assert abs(q["mushroom_radius"]["value"] - 7.2226e-3) < 0.01e-3


def test_energy_budget_closes_with_the_contact_loss(record):
    q = record["quantities"]
    parts = sum(q[k]["value"] for k in ("energy_plastic", "energy_elastic", "energy_kinetic", "energy_contact_loss"))
    assert abs(q["energy_balance"]["value"]) < 0.005  # measured 4e-5
    assert abs(parts - 1.0) < 0.005
    assert q["energy_plastic"]["value"] > 0.98  # the independent 20 x 200: 99.49 %
    assert q["energy_kinetic"]["value"] < 0.002 and q["energy_elastic"]["value"] < 0.003
    # the kinematic wall removes at least the face layer's kinetic energy, 1 / (2 n_z) = 1 %
    assert 0.01 <= q["energy_contact_loss"]["value"] < 0.02
    # and the internal work is the stored energy plus the dissipation (to the hypoelastic path error)
    e = record["dynamics"]["energy"]
    assert abs(e["work"] - e["elastic"] - e["plastic"]) < 0.002 * record["dynamics"]["energy0"]


def test_each_declared_effect_reports_its_own_time(record):
    assert record["effects"] == ["contact", "dynamics", "plasticity"]
    for name in ("contact", "plasticity", "dynamics"):
        assert record["timings"][name] > 0


def test_without_contact_the_bar_flies_on_and_no_wall_time_is_recorded(tmp_path_factory):
    def change(d):
        del d["effects"]["contact"]
        d["effects"]["dynamics"]["t_end"] = 2e-6

    rec = _run(tmp_path_factory, change)
    assert rec["status"] == "ok", rec.get("error")
    assert "contact" not in rec["timings"] and "contact" not in rec["effects"]
    vz = np.asarray(rec["history"]["top_vz"])
    assert np.allclose(vz, -227.0, rtol=1e-12)
    assert "final_length" not in rec["quantities"]  # needs the wall


def test_without_plasticity_the_bar_rebounds_elastically(tmp_path_factory):
    def change(d):
        del d["effects"]["plasticity"]
        d["effects"]["dynamics"]["t_end"] = 25e-6  # past 2 L / c_0 = 17.9 us

    rec = _run(tmp_path_factory, change)
    assert rec["status"] == "ok", rec.get("error")
    h = rec["history"]
    k = np.asarray(h["kinetic"])
    # elastic: after the contact most of the energy is kinetic again (the face layer's 1 / (2 n_z) is lost)
    assert k[-1] / k[0] > 0.85
    assert rec["dynamics"]["contact"]["t_last"] < 22e-6
    assert rec["dynamics"]["eps_p_max"] == 0.0


def test_a_step_above_the_stable_one_is_stopped_by_the_monitor(tmp_path_factory):
    def change(d):
        # 5.3x the stable-step bound 5.6e-8 s of the undeformed mesh
        d["effects"]["dynamics"] = {"dt": 3e-7, "t_end": 20e-6}

    rec = _run(tmp_path_factory, change)
    assert rec["status"] == "failed"
    assert "stable step" in rec["error"], rec["error"]


def test_the_reference_asks_for_its_element(tmp_path_factory):
    from meshverify.errors import SceneError

    def change(d):
        d["method"]["element"] = "P1"

    with pytest.raises(SceneError, match="method.element"):
        _run(tmp_path_factory, change)
