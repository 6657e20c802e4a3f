"""Bad input never crashes with a traceback, never hangs and never writes half a result (issue 15;
the first rows of its table: output folders, CLI numbers, pickling of input errors, strict JSON)."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import pytest

from meshverify.atomic import strict, write_json_atomic
from meshverify.errors import SceneError

ROOT = Path(__file__).parent.parent
SCENE = str(ROOT / "scenes" / "fem" / "poisson_sine.toml")


@pytest.mark.parametrize(("args", "fragment"), [
    (["run", SCENE, "--out", ""], "error: --out = '' is empty"),
    (["run", SCENE, "--out", str(ROOT / "src" / "meshverify" / "out")], "is inside the installed package"),
    (["run", SCENE, "--out", SCENE + "/out"], "goes through the file"),
    (["study", str(ROOT / "studies" / "patch_tests.toml"), "--out", ""], "error: --out = '' is empty"),
])
def test_bad_output_folders_are_refused_before_anything_runs(cli, args, fragment):
    code, out, err = cli(*args)
    assert code == 2 and fragment in err and "Traceback" not in err


@pytest.mark.parametrize("args", [["modes", SCENE, "--k", "-3"], ["modes", SCENE, "--k", "0"],
                                  ["study", SCENE, "--out", "x", "--jobs", "0"],
                                  ["study", SCENE, "--out", "x", "--jobs", "-1"]])
def test_counts_must_be_positive(args, capsys):
    from meshverify.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2 and "is not a positive integer" in capsys.readouterr().err


def test_an_input_error_survives_a_process_boundary():
    err = pickle.loads(pickle.dumps(SceneError("bench.sizes", 0, "positive numbers", "is not positive")))
    assert isinstance(err, SceneError) and str(err) == "bench.sizes = 0 is not positive; allowed: positive numbers"


def test_result_files_are_strict_json(tmp_path):
    record = {"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf"), "e": 2}}
    write_json_atomic(tmp_path / "r.json", record)

    def refuse(token):
        raise ValueError(token)

    assert json.loads((tmp_path / "r.json").read_text(), parse_constant=refuse) == \
        {"a": None, "b": [1.0, None], "c": {"d": None, "e": 2}}
    assert strict({"x": math.pi}) == {"x": math.pi}


# ---- explicit steps above the stable one (issue 15, item 2) -----------------------------------

_BAR = {"problem": {"name": "bar_1d"}, "nodes": {"kind": "grid", "spacing": 0.01},
        "outputs": {"vtu": False, "norms": []}}


@pytest.fixture(scope="module")
def stable_steps():
    """dt_critical of SPH and bond-based PD on the 1D bar, read from a short run at cfl 0.5."""
    from meshverify.loader import scene_from_dict
    from meshverify.run import run_scene

    out = {}
    for name, method in (("sph", {"name": "sph"}), ("pd", {"name": "pd", "model": "bond"})):
        r = run_scene(scene_from_dict({**_BAR, "method": method, "effects": {"dynamics": {"cfl": 0.5, "t_end": 0.05}}}))
        assert r["status"] == "ok", r.get("error")
        out[name] = (method, r["dynamics"]["dt_critical"])
    return out


@pytest.mark.parametrize("method", ["sph", "pd"])
@pytest.mark.parametrize("ratio", [1.02, 1.1, 3.0, 5.7])
def test_a_fixed_step_above_the_stable_one_is_refused_up_front(stable_steps, method, ratio):
    """The issue's cases: SPH and PD on the 1D bar at 1.02x ... 5.7x the stable step ran to status ok
    (energy up five orders of magnitude at 5.7x); now status failed before the first step, the
    record strict JSON, with the ratio and the step that works."""
    from meshverify.loader import scene_from_dict
    from meshverify.run import run_scene

    table, dtc = stable_steps[method]
    r = run_scene(scene_from_dict({**_BAR, "method": table,
                                   "effects": {"dynamics": {"dt": ratio * dtc, "t_end": 0.3}}}))
    assert r["status"] == "failed"
    assert r["error"].startswith("explicit run refused before the first step: ")
    assert f"is {ratio:.3g} times the stable step {dtc:.4g}" in r["error"]
    assert f"set effects.dynamics.dt <= {dtc:.4g}" in r["error"]
    json.loads(json.dumps(strict(r)), parse_constant=lambda t: (_ for _ in ()).throw(ValueError(t)))


# ---- expressions: sizes bounded before sympy, singular values found on nodes and boundary -----

@pytest.mark.parametrize(("u", "fragment"), [
    ("9**9**9", "has a power of about 10^3.7e+08 (numbers up to 10^300)"),
    ("2^2^2^2^2", "has a power of about 10^1.97e+04"),
    ("10**400*x", "has a power of about 10^400"),
    ("1" * 40 + "*x", "has a number of 40 digits (at most 30)"),
    ("x+" * 1500 + "x", "characters long (at most 2000)"),
    ("1/(x-0.5)", "has a non-finite value on the domain, e.g. at (0.5, "),
    ("log(x)", "has a non-finite value on the domain, e.g. at (0, "),
])
def test_bad_expressions_are_input_errors(u, fragment):
    """9**9**9 never returned before (sympy computed a 370-million-digit integer)."""
    from meshverify.loader import scene_from_dict

    with pytest.raises(SceneError) as e:
        scene_from_dict({"problem": {"name": "manufactured", "u": u}, "method": {"name": "fem"},
                         "nodes": {"kind": "grid", "spacing": 0.1}})
    assert fragment in str(e.value) and len(str(e.value)) < 600


def test_a_long_value_is_named_not_echoed():
    msg = str(SceneError("problem.u", "x" * 200_000, "an expression", "is too long"))
    assert msg.startswith("problem.u = 'xxx") and "... (200002 characters) is too long" in msg and len(msg) < 300


@pytest.mark.parametrize(("effects", "expected"), [({"gravity": False}, {}), ({"dynamics": False}, {})])
def test_an_effect_set_to_false_is_off(effects, expected):
    """`gravity = false` switched gravity on before (issue 15, item 1): false now means not declared."""
    from meshverify.loader import scene_from_dict

    scene = scene_from_dict({"problem": {"name": "cooks_membrane"}, "method": {"name": "fem"},
                             "nodes": {"kind": "grid", "spacing": 10.0}, "effects": effects})
    assert dict(scene.effects) == expected


def test_a_non_finite_list_entry_is_an_input_error():
    from meshverify.loader import scene_from_dict

    with pytest.raises(SceneError, match=r"effects.gravity.g = \[nan, 0.0\] has a non-finite entry"):
        scene_from_dict({"problem": {"name": "cooks_membrane"}, "method": {"name": "fem"},
                         "nodes": {"kind": "grid", "spacing": 10.0},
                         "effects": {"gravity": {"g": [float("nan"), 0.0]}}})
