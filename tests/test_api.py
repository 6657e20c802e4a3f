"""The Python API (issue 16, item 1): the README's example runs, and each function returns what the
command line computes for the same input."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import meshverify as mv
from meshverify.errors import SceneError

ROOT = Path(__file__).parent.parent
SCENE = {"problem": {"name": "poisson_sine"}, "method": {"name": "rkpm", "integration": "scni"},
         "nodes": {"kind": "grid", "spacing": 0.1}, "outputs": {"vtu": False}}


def test_every_name_in_all_is_there():
    assert set(mv.__all__) >= {"run", "load_scene", "scene_from_dict", "study", "patch", "modes", "Result"}
    for name in mv.__all__:
        assert getattr(mv, name) is not None


def test_run_returns_the_record_and_a_solution_that_evaluates(tmp_path):
    result = mv.run(SCENE, out=tmp_path / "o")
    assert result.ok and result.status == "ok"
    on_disk = json.loads((tmp_path / "o" / "result.json").read_text())
    assert result.errors["energy"] == pytest.approx(on_disk["errors"]["energy"], rel=1e-12)
    # u_h at the centre against the exact u = sin(pi x) sin(pi y): within the measured L2 error's size
    u = result.evaluate(np.array([[0.5, 0.5]]))
    assert u.shape == (1, 1) and abs(u[0, 0] - 1.0) < 0.02
    g = result.gradient(np.array([[0.25, 0.5]]))
    assert g.shape == (1, 1, 2) and g[0, 0, 0] == pytest.approx(np.pi * np.cos(np.pi / 4), rel=0.05)
    assert result.values.shape == (len(result.nodes), 1)


def test_a_failed_run_has_no_solution_and_says_why():
    bad = {**SCENE, "method": {"name": "rkpm", "integration": "scni", "basis": 2, "support": 1.2}}
    result = mv.run(bad)
    assert result.status == "failed" and result.solution is None
    with pytest.raises(SceneError, match="has no solution \\(the run failed: RK moment matrix"):
        result.evaluate(np.zeros((1, 2)))


def test_bad_input_is_a_scene_error():
    with pytest.raises(SceneError, match="method.integration = 'scnii'"):
        mv.run({**SCENE, "method": {"name": "rkpm", "integration": "scnii"}})
    with pytest.raises(SceneError, match="is not a scene"):
        mv.run(42)
    with pytest.raises(AttributeError, match="Result has no field 'nope'"):
        _ = mv.run(SCENE).nope


def test_study_returns_the_results_table(tmp_path):
    table = mv.study(ROOT / "studies" / "patch_tests.toml", out=tmp_path / "p", quick=True, report=False)
    assert len(table) > 0 and set(table["status"]) == {"ok"}
    assert (tmp_path / "p" / "results.parquet").is_file()


def test_modes_counts_the_rigid_modes_of_a_free_square(tmp_path):
    out = mv.modes({"problem": {"name": "free_square"}, "method": {"name": "rkpm", "integration": "scni"},
                    "nodes": {"kind": "grid", "spacing": 0.2}}, k=4, out=tmp_path)
    assert out["n_rigid"] == 3 and out["n_spurious"] == 0
    assert (tmp_path / "lowest_mode.png").is_file()
    assert json.loads((tmp_path / "modes.json").read_text())["n_rigid"] == 3


def test_the_readme_example_runs():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Python API\n.*?```python\n(.*?)```", text, re.S)
    assert block, "README has a '## Python API' section with a python block"
    namespace: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)  # noqa: S102 - the README's own example
    assert namespace["result"].status == "ok"


def test_api_names_win_over_submodules_of_the_same_name():
    import meshverify.modes
    import meshverify.patch
    import meshverify.run  # noqa: F401 - imported to set the submodule attributes
    from meshverify.run import run_scene

    assert callable(run_scene) and mv.run.__module__ == "meshverify.api"
    assert mv.patch.__module__ == "meshverify.api" and mv.modes.__module__ == "meshverify.api"
