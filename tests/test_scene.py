"""Scene validation: every bad input gets a message naming key, value and what is allowed, and
nothing is written."""

from __future__ import annotations

import json

import meshio
import numpy as np
import pytest

from meshverify.errors import SceneError
from meshverify.scene import load_scene, scene_from_dict


def _set(scene: dict, dotted: str, value) -> dict:
    *path, last = dotted.split(".")
    t = scene
    for p in path:
        t = t.setdefault(p, {})
    if value is DELETE:
        t.pop(last, None)
    else:
        t[last] = value
    return scene


DELETE = object()

# (dotted key to change, new value, exact message the user must see)
BAD_INPUTS = [
    ("method.elemnt", "P2",
     "method.elemnt = 'P2' is an unknown key (did you mean 'element'?); allowed: 'element', 'solver'"),
    ("nodse", {"spacing": 1.0},
     "nodse = {'spacing': 1.0} is an unknown key (did you mean 'nodes'?); allowed: 'name', 'problem', "
     "'material', 'nodes', 'method', 'effects', 'outputs'"),
    ("method", DELETE, "[method] = (missing) is required; allowed: a [method] table"),
    ("problem.name", DELETE, "problem.name = (missing) is required; allowed: a string"),
    ("nodes.spacing", DELETE, "nodes.spacing = (missing) is required; allowed: float, in (0, inf)"),
    ("material.E", -1.0, "material.E = -1.0 is out of range; allowed: float, in (0, inf)"),
    ("material.E", 0.0, "material.E = 0.0 is out of range; allowed: float, in (0, inf)"),
    ("material.nu", 0.5, "material.nu = 0.5 is out of range; allowed: float, in (-1, 0.5)"),
    ("material.nu", -1.0, "material.nu = -1.0 is out of range; allowed: float, in (-1, 0.5)"),
    ("material.plane", "axisymmetric",
     "material.plane = 'axisymmetric' is not allowed; allowed: 'stress', 'strain'"),
    ("nodes.spacing", 0.0, "nodes.spacing = 0.0 is out of range; allowed: float, in (0, inf)"),
    ("nodes.spacing", -0.5, "nodes.spacing = -0.5 is out of range; allowed: float, in (0, inf)"),
    ("nodes.spacing", 20.0,
     "nodes.spacing = 20.0 is not allowed; allowed: (0, 12]: the spacing must not exceed the domain's "
     "smallest extent 12"),
    ("problem.name", "timoshenko", "problem.name = 'timoshenko' is an unknown problem; allowed: "),
    ("problem.Lenght", 10.0, "problem.Lenght = 10.0 is an unknown key (did you mean 'L'?)"),
    ("method.name", "rkqm", "method.name = 'rkqm' is an unknown method; allowed: "),
    ("method.element", "P3", "method.element = 'P3' is not allowed; allowed: 'P1', 'P2', 'Q1', 'Q2'"),
    ("effects.magnetism", {"B": 1.0}, "effects.magnetism = {'B': 1.0} is an unknown effect; allowed: "),
    ("effects.fracture", {"G0": 100.0},
     "effects.fracture = {'G0': 100.0} is not supported by method 'fem' in a static run; allowed: "
     "methods that support it in static runs: pd"),
    ("effects.gravity", {"g": [0.0, -9.81, 0.0]},
     "effects.gravity.g = [0.0, -9.81, 0.0] is not allowed; allowed: a list of two numbers [gx, gy]"),
    ("nodes.kind", "hexagonal",
     "nodes.kind = 'hexagonal' is not allowed; allowed: 'grid', 'perturbed', 'random', 'file'"),
    ("outputs.norms", ["l2", "h2"], "outputs.norms = 'h2' is not a known entry; allowed: 'l2', 'h1'"),
]


@pytest.mark.parametrize("key,value,message", BAD_INPUTS, ids=[b[0] + "=" + repr(b[1]) for b in BAD_INPUTS])
def test_bad_scene_gets_clear_message_and_writes_nothing(key, value, message, base_scene, write_scene,
                                                         cli, tmp_path):
    path = write_scene(_set(base_scene, key, value))
    out = tmp_path / "out"
    code, stdout, stderr = cli("run", path, "--out", out)
    assert code == 2
    assert stderr.startswith("error: " + message), stderr
    assert "Traceback" not in stderr + stdout
    assert not out.exists()


def test_unsupported_effect_lists_the_methods_that_support_it(base_scene):
    base_scene["effects"] = {"artificial_stress": {}}
    with pytest.raises(SceneError) as info:
        scene_from_dict(base_scene)
    assert str(info.value).endswith("effects.artificial_stress = {} does not act in a static run (declare "
                                    "effects.dynamics for an explicit run); allowed: explicit runs")
    explicit = {"problem": {"name": "oscillating_plate"}, "method": {"name": "fem", "element": "P1"},
                "nodes": {"spacing": 0.01}}
    for name, others in (("artificial_stress", "sph"), ("damping", "pd, rkpm, sph")):
        with pytest.raises(SceneError) as info:
            scene_from_dict({**explicit, "effects": {"dynamics": {}, name: {"coefficient": 1.0} if name == "damping"
                                                     else {}}})
        assert str(info.value).endswith(f"is not supported by method 'fem' in an explicit run; allowed: methods "
                                        f"that support it in explicit runs: {others}")
    from meshverify.effects import EFFECTS, Effect, register_effect

    @register_effect
    class Unsupported(Effect):  # an effect that no installed method supports
        name = "test_unsupported"
        doc = "a throw-away effect"

    base_scene["effects"] = {"test_unsupported": {}}
    try:
        with pytest.raises(SceneError) as info:
            scene_from_dict(base_scene)
    finally:
        del EFFECTS["test_unsupported"]
    # the message says so instead of listing nothing
    assert str(info.value).endswith("allowed: no installed method supports it in static runs yet")


def test_missing_node_file(base_scene, write_scene, cli, tmp_path):
    base_scene["nodes"] = {"kind": "file", "file": str(tmp_path / "nope.vtu")}
    code, _, err = cli("run", write_scene(base_scene), "--out", tmp_path / "out")
    assert code == 2
    assert err.startswith(f"error: nodes.file = '{tmp_path / 'nope.vtu'}' does not exist; allowed: the path of "
                          "an existing mesh file")
    assert not (tmp_path / "out").exists()


def test_node_file_without_points(base_scene, write_scene, cli, tmp_path):
    empty = tmp_path / "empty.msh"
    meshio.write(empty, meshio.Mesh(np.zeros((0, 3)), [("triangle", np.zeros((0, 3), int))]))
    base_scene["nodes"] = {"kind": "file", "file": str(empty)}
    code, _, err = cli("run", write_scene(base_scene), "--out", tmp_path / "out")
    assert code == 2
    assert err.startswith(f"error: nodes.file = '{empty}' has no points; allowed: a mesh file with at least "
                          "one point"), err
    assert not (tmp_path / "out").exists()


def test_invalid_toml_and_missing_scene(tmp_path, cli):
    bad = tmp_path / "bad.toml"
    bad.write_text("[problem\nname = 1\n")
    code, _, err = cli("run", bad)
    assert code == 2 and err.startswith(f"error: scene file '{bad}' is not valid TOML")
    code, _, err = cli("run", tmp_path / "missing.toml")
    assert code == 2 and err == f"error: scene file '{tmp_path / 'missing.toml'}' does not exist\n"


def test_material_for_poisson_is_rejected(base_scene):
    base_scene["problem"] = {"name": "poisson_sine"}
    base_scene["nodes"]["spacing"] = 0.25
    with pytest.raises(SceneError, match=r"^material = \{.*\} is not used: problem 'poisson_sine' is a scalar"):
        scene_from_dict(base_scene)


def test_free_floating_problem_is_refused_before_solving(base_scene, write_scene, cli, tmp_path):
    base_scene["problem"] = {"name": "free_square"}
    base_scene.pop("material")
    base_scene["nodes"]["spacing"] = 0.25
    code, _, err = cli("run", write_scene(base_scene), "--out", tmp_path / "out")
    assert code == 2
    assert err.startswith("error: problem.name = 'free_square' has no essential boundary conditions")
    assert not (tmp_path / "out").exists()


def test_valid_scene_is_frozen_with_defaults_and_a_stable_key(base_scene, write_scene):
    scene = load_scene(write_scene(base_scene))
    assert scene.problem.params["L"] == 48.0 and scene.problem.params["P"] == 1000.0
    assert scene.material.nu == 0.3 and scene.material.plane == "stress"
    assert scene.outputs.norms == ("l2", "h1", "energy", "max_abs")
    with pytest.raises(TypeError):
        scene.problem.params["L"] = 1.0  # frozen
    again = scene_from_dict(json.loads(json.dumps(scene.to_dict())))
    assert again.key() == scene.key()
    base_scene["nodes"]["spacing"] = 2.0
    assert scene_from_dict(base_scene).key() != scene.key()
