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


# ---- study files and studies that survive faults (issue 15, items 6 and 8) ---------------------

_STUDY = """name = "t"
kind = "run"
{top}
[base]
problem = {{ name = "poisson_sine" }}
nodes = {{ spacing = 0.25 }}
[sweep]
methods = [{{ name = "fem", element = "P1" }}]
product = {{ "nodes.spacing" = {spacings} }}
{tail}
"""


@pytest.mark.parametrize(("top", "spacings", "tail", "flags", "message"), [
    ("", "[0.25, 0.125]", '[expected_rates]\n"fem-P1" = 2.0',
     [], "error: expected_rates.fem-P1 = 2.0 is not a table; allowed: a table norm -> rate, e.g. { l2 = 2.0 }"),
    ("", "[0.25, 0.125]", '[expected_rates]\n"fem-P1" = { linf = 2.0 }', [], "expected_rates.fem-P1.linf = 2.0 is not a norm"),
    ("", "[0.25, 0.125]", '[quick]\n"nodes.spacing" = 0.5', ["--quick"],
     "error: quick.nodes.spacing = 0.5 is not a non-empty list; allowed: a non-empty list of values"),
    ("", "[0.25, 0.125]", '[quick]\n"nodes.spacing" = "0.5"', [], "quick.nodes.spacing = '0.5' is not a non-empty list"),
    ("", "[[0.1, 0.2]]", "", [],
     "error: run 0 (fem-P1, {'nodes.spacing': [0.1, 0.2]}): nodes.spacing = [0.1, 0.2] is not a number; allowed: a number"),
    ('norms = ["linf"]', "[0.25]", "", [], "norms = ['linf'] names 'linf', which is not a norm"),
    ("error_levels = [0.1, -1]", "[0.25]", "", [], "error_levels = [0.1, -1.0] has -1.0, which is not > 0"),
    ("", "[0.25]", "", ["--scheduler", "not a url"], "--scheduler = 'not a url' is not a scheduler address"),
    ("", "[0.25]", "", ["--scheduler", "tcp://127.0.0.1:1"], "--scheduler 'tcp://127.0.0.1:1': nothing listens there"),
])
def test_study_file_errors_are_caught_before_any_run(tmp_path, cli, top, spacings, tail, flags, message):
    path = tmp_path / "s.toml"
    path.write_text(_STUDY.format(top=top, spacings=spacings, tail=tail))
    out = tmp_path / "out"
    code, _, err = cli("study", path, "--out", out, "--no-progress", *flags)
    assert code == 2 and message in err and "Traceback" not in err, err
    assert not out.exists()  # nothing written


@pytest.mark.parametrize("content", ["[]", '{"version": "0.1.0", "status": "ok"}', "{not json", ""])
def test_a_damaged_or_foreign_cached_record_is_recomputed(tmp_path, cli, content):
    path = tmp_path / "s.toml"
    path.write_text(_STUDY.format(top="", spacings="[0.25]", tail=""))
    out = tmp_path / "out"
    assert cli("study", path, "--out", out, "--no-progress", "--no-report")[0] == 0
    (record,) = out.glob("runs/*/result.json")
    record.write_text(content)
    code, stdout, _ = cli("study", path, "--out", out, "--no-progress", "--no-report")
    assert code == 0 and "ran 1, cached 0, failed 0" in stdout
    assert json.loads(record.read_text())["status"] == "ok"


def test_a_failed_run_is_counted_on_a_rerun_without_retry(tmp_path, cli):
    path = tmp_path / "s.toml"
    path.write_text(_STUDY.format(top="", spacings="[0.25]", tail=""))
    out = tmp_path / "out"
    cli("study", path, "--out", out, "--no-progress", "--no-report")
    (record,) = out.glob("runs/*/result.json")
    data = json.loads(record.read_text())
    record.write_text(json.dumps({**data, "status": "failed", "error": "SolveError: made up"}))
    code, stdout, err = cli("study", path, "--out", out, "--no-progress", "--no-report", "--no-retry-failed")
    assert "ran 0, cached 1, failed 1" in stdout and "SolveError: made up" in err


@pytest.mark.slow
def test_killing_one_worker_fails_its_run_and_the_study_goes_on(tmp_path):
    """kill -9 of the worker of one run (what the out-of-memory killer does) in a 2-worker study:
    that run is failed with the signal, every other run is done, parquet and report are written."""
    import os
    import signal
    import subprocess
    import sys
    import time

    import pandas as pd

    study = tmp_path / "k.toml"
    study.write_text("""name = "k"
kind = "run"
norms = []
error_levels = []
[base]
problem = { name = "taylor_bar" }
nodes = { kind = "grid", spacing = 0.64e-3 }
method = { name = "fem", element = "Q1" }
effects = { dynamics = { cfl = 0.9 }, plasticity = { yield_stress = 0.4e9, hardening = 0.1e9 }, contact = { point = [0.0, 0.0], normal = [0.0, 1.0] } }
outputs = { norms = [], vtu = false }
[sweep]
product = { "effects.dynamics.t_end" = [20e-6, 25e-6, 30e-6, 35e-6] }
""")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "meshverify", "study", str(study), "--out", str(out), "--jobs", "2",
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    marker, deadline = None, time.monotonic() + 120
    while marker is None and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        marker = next(iter(out.glob("runs/*/.worker")), None)
    assert marker is not None, "no run started"
    killed = marker.parent.name
    os.kill(int(marker.read_text()), signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0 and "Traceback" not in stderr, stderr
    table = pd.read_parquet(out / "results.parquet").set_index("run_id")
    assert table.loc[killed, "status"] == "failed"
    assert "was killed by signal 9 (SIGKILL)" in table.loc[killed, "error"]
    assert (table.drop(index=killed)["status"] == "ok").all() and len(table) == 4
    assert (out / "report.md").is_file() and not list(out.glob("runs/*/.worker"))
