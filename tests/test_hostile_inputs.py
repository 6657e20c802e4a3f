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

#: every case of this module runs under these bounds: a hang or a blow-up fails the case
CASE_SECONDS = 120
CASE_EXTRA_MEMORY_GB = 6


@pytest.fixture(autouse=True)
def bounded_case():
    """A per-case timeout (SIGALRM) and an address-space cap of the current size plus
    CASE_EXTRA_MEMORY_GB (RLIMIT_AS), both restored after the case; Unix only."""
    import resource
    import signal

    def timeout(signum, frame):
        raise TimeoutError(f"the case ran longer than {CASE_SECONDS} s")

    previous = signal.signal(signal.SIGALRM, timeout)
    signal.alarm(CASE_SECONDS)
    limits = resource.getrlimit(resource.RLIMIT_AS)
    try:
        size = int(Path("/proc/self/statm").read_text().split()[0]) * resource.getpagesize()
        cap = size + int(CASE_EXTRA_MEMORY_GB * 2**30)
        if limits[1] == resource.RLIM_INFINITY or cap < limits[1]:
            resource.setrlimit(resource.RLIMIT_AS, (cap, limits[1]))
    except (OSError, ValueError):
        pass
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        resource.setrlimit(resource.RLIMIT_AS, limits)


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


# ---- the rest of the table: bounded sizes, files, folders, arguments (issue 15, items 2, 6, 9-11) --

def _scene_file(tmp_path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


_SMALL = 'name = "s"\n[problem]\nname = "poisson_sine"\n[method]\nname = "fem"\n[nodes]\n'


@pytest.mark.parametrize(("nodes", "method", "effects", "fragment"), [
    ("spacing = 1e-6", "", "", "nodes.spacing = 1e-06 asks for about 3.6e+10 GB: 1e+12 nodes"),
    ('kind = "random"\nspacing = 1e-4', "", "", "asks for about 3.6"),
    ("spacing = 0.1", 'name = "rkpm"\nintegration = "gauss"\norder = 100000', "", "1e+12 points x 12.6 neighbours"),
])
def test_a_scene_too_large_for_the_machine_is_refused_before_it_allocates(tmp_path, cli, nodes, method, effects,
                                                                         fragment):
    method = method or 'name = "fem"'
    text = _SMALL.replace('[method]\nname = "fem"\n', "[method]\n" + method + "\n") + nodes + "\n" + effects
    code, _, err = cli("run", _scene_file(tmp_path, text), "--out", tmp_path / "o")
    assert code == 2 and fragment in err and "raise it with --max-memory GB" in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("dynamics", ["t_end = 1e12", "t_end = 1e300", "dt = 1e-300"])
def test_an_explicit_run_of_absurdly_many_steps_is_refused_before_the_first(tmp_path, cli, dynamics):
    text = ('name = "w"\n[problem]\nname = "bar_1d"\n[method]\nname = "pd"\n[nodes]\nspacing = 0.01\n'
            f"[effects]\ndynamics = {{ {dynamics} }}\n")
    code, _, err = cli("run", _scene_file(tmp_path, text))
    assert code == 2 and "time steps (t_end / dt); refused before the first step" in err, err


def test_the_limits_can_be_raised_and_lowered(tmp_path, cli):
    path = _scene_file(tmp_path, _SMALL + "spacing = 0.01\n")
    code, _, err = cli("run", path, "--max-memory", "0.000001")
    assert code == 2 and "within the memory limit of 1e-06 GB" in err
    assert cli("run", path, "--max-memory", "0")[0] == 0  # 0 = no limit
    import os

    assert "MESHVERIFY_MAX_MEMORY_GB" not in os.environ  # the command gave the environment back


def test_the_size_estimate_is_an_upper_order_of_magnitude_of_the_measured_peak():
    """The estimate is for refusing absurd scenes: it must not be far below what a run really takes
    (measured: fem P1 on poisson_sine at h = 0.004, 63k dofs)."""
    from meshverify.limits import estimate
    from meshverify.loader import scene_from_dict
    from meshverify.methods import get_method
    from meshverify.run import run_scene

    scene = scene_from_dict({"problem": {"name": "poisson_sine"}, "method": {"name": "fem"},
                             "nodes": {"spacing": 0.004}, "outputs": {"vtu": False, "norms": []}})
    size = estimate(scene, scene.build_problem(), get_method("fem"))
    cost = run_scene(scene)["cost"]
    added_gb = (cost["peak_rss_mb"] - cost["rss_start_mb"]) / 1e3
    assert 62_000 < size["n_nodes"] < 64_000
    assert added_gb / 10 < size["memory_gb"] < 30 * added_gb + 0.05, (size, added_gb)


def _mesh(tmp_path, points) -> str:
    import meshio
    import numpy as np

    pts = np.column_stack([np.asarray(points, float), np.zeros(len(points))])
    path = tmp_path / "m.vtu"
    meshio.write(path, meshio.Mesh(pts, [("vertex", np.arange(len(pts)).reshape(-1, 1))]))
    return str(path)


@pytest.mark.parametrize(("points", "fragment"), [
    ([[0, 0], [1, 0], [float("nan"), 0.5], [0, 1]], "has 1 points with a non-finite coordinate (point 2)"),
    ([[0, 0], [1, 0], [1, 0], [0, 1]], "has 2 points that coincide with another"),
    ([[0.5, 0.5]], "has 1; allowed: at least 3 points"),
    ([[0, 0], [1, 0], [0, 1], [2.0, 2.0]], "has 1 points outside the domain, e.g. point 3 at [2.0, 2.0]"),
])
def test_bad_mesh_files_are_input_errors(tmp_path, cli, points, fragment):
    text = _SMALL + f'kind = "file"\nfile = "{_mesh(tmp_path, points)}"\n'
    code, _, err = cli("run", _scene_file(tmp_path, text))
    assert code == 2 and fragment in err and "Traceback" not in err, err


def test_a_garbled_vtu_is_an_input_error_not_an_exit(tmp_path, cli):
    (tmp_path / "g.vtu").write_text("<VTKFile type='UnstructuredGrid'><garbage")
    code, _, err = cli("run", _scene_file(tmp_path, _SMALL + f'kind = "file"\nfile = "{tmp_path / "g.vtu"}"\n'))
    assert code == 2 and "nodes.file" in err and "cannot be read" in err


def test_nodes_file_is_relative_to_the_scene_not_the_current_folder(tmp_path, cli, monkeypatch):
    import meshio

    _mesh(tmp_path, [[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0.5]])
    scene = _scene_file(tmp_path, _SMALL + 'kind = "file"\nfile = "m.vtu"\n')
    monkeypatch.chdir(tmp_path.parent)
    assert meshio.read(tmp_path / "m.vtu").points.shape[0] == 5
    code, out, err = cli("run", scene)
    assert code == 0 and "nodes    5 " in out, err


@pytest.mark.parametrize(("content", "fragment"), [
    (bytes(range(128, 256)), "is not UTF-8 text (byte 0x80 at position 0)"),
    ('name = "caf\xe9"\n'.encode("latin-1"), "is not UTF-8 text (byte 0xe9 at position 11)"),
])
def test_a_scene_that_is_not_utf8_is_an_input_error(tmp_path, cli, content, fragment):
    path = tmp_path / "s.toml"
    path.write_bytes(content)
    code, _, err = cli("run", path)
    assert code == 2 and fragment in err


def test_a_negative_seed_is_an_input_error(tmp_path, cli):
    text = _SMALL + 'kind = "perturbed"\nspacing = 0.25\nseed = -1\n'
    code, _, err = cli("run", _scene_file(tmp_path, text))
    assert code == 2 and "nodes.seed = -1 is out of range" in err


def test_out_folders_that_cannot_hold_the_outputs_are_refused(tmp_path, cli):
    path = _scene_file(tmp_path, _SMALL + "spacing = 0.25\n")
    code, _, err = cli("run", path, "--out", "/proc/meshverify-x")
    assert code == 2 and "cannot be written" in err
    (tmp_path / "o" / "result.json").mkdir(parents=True)
    code, _, err = cli("run", path, "--out", tmp_path / "o")
    assert code == 2 and "holds a folder named 'result.json', where meshverify writes a file" in err
    assert list((tmp_path / "o").iterdir()) == [tmp_path / "o" / "result.json"]


def test_a_run_into_an_earlier_runs_folder_leaves_none_of_its_outputs(tmp_path, cli):
    out = tmp_path / "o"
    assert cli("run", _scene_file(tmp_path, _SMALL + "spacing = 0.25\n"), "--out", out)[0] == 0
    assert (out / "fields.vtu").is_file()
    (out / "history.png").write_bytes(b"an older run's picture")
    novtu = _scene_file(tmp_path, _SMALL + "spacing = 0.25\n[outputs]\nvtu = false\n", "n.toml")
    code, stdout, _ = cli("run", novtu, "--out", out)
    assert code == 0 and sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert stdout.strip().endswith(f"wrote    {out}/result.json")


@pytest.mark.parametrize(("args", "fragment"), [
    (["--sizes", "abc"], "--sizes = 'abc' has 'abc', which is not a number"),
    (["--sizes", "0"], "--sizes = '0' has 0, which is out of range"),
    (["--integrations", "foo"], "--integrations = 'foo' names 'foo', which is not a scheme"),
    (["--suite", "sph", "--steps", "-5"], "--steps = '-5' has -5, which is out of range"),
    (["--suite", "sph", "--sizes", "1e3,2e3", "--steps", "1,2,3"], "one value or one per size (2)"),
])
def test_bench_arguments_are_checked_before_anything_runs(cli, args, fragment):
    code, _, err = cli("bench", *args)
    assert code == 2 and fragment in err and "Traceback" not in err, err


# ---- feedback (issue 16, item 5) -----------------------------------------------------------------

def test_verbose_prints_one_line_per_phase_and_quiet_none(tmp_path, cli):
    path = _scene_file(tmp_path, _SMALL + "spacing = 0.25\n")
    _, _, err = cli("run", path, "-v")
    phases = [line.split()[1] for line in err.splitlines() if line.startswith("s: ")]
    assert {"nodes", "assemble", "solve", "post"} <= set(phases), err
    _, _, err = cli("run", path, "-q")
    assert err == ""


def test_progress_forces_a_bar_on_a_stream_that_is_not_a_terminal(tmp_path, cli):
    text = ('name = "w"\n[problem]\nname = "bar_1d"\n[method]\nname = "pd"\n[nodes]\nspacing = 0.01\n'
            "[effects]\ndynamics = { t_end = 1e-3 }\n")
    path = _scene_file(tmp_path, text)
    assert "explicit run" not in cli("run", path)[2]
    assert "explicit run" in cli("run", path, "--progress")[2]


def test_modes_says_what_its_numbers_mean_and_gives_a_verdict(cli, tmp_path):
    """DNI on the free square is stable at h = 0.1 (r_min 0.131); one Gauss point per cell leaves
    three patterns at r = 7.8e-8, zero-energy modes the eigenvalue count's tolerance misses."""
    scene = ROOT / "scenes" / "rkpm" / "free_square.toml"
    code, out, _ = cli("modes", scene)
    assert code == 0 and "meaning          r = energy of a deformation pattern" in out
    assert "verdict          STABLE at this resolution: no spurious zero mode, r_min = 0.131" in out
    g1 = tmp_path / "g1.toml"
    g1.write_text(scene.read_text().replace('integration = "dni"', 'integration = "gauss"\norder = 1'))
    code, out, _ = cli("modes", g1)
    assert "verdict          UNSTABLE: 3 pattern(s) with r < 1e-06 (r_min = 7.81e-08)" in out


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_interrupting_a_study_stops_its_workers_at_once(tmp_path, sig):
    """Ctrl-C (SIGINT) or kill (SIGTERM) of a 2-worker study: exit 130 within seconds, and no worker
    process left computing (issue 15, item 6)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    study = tmp_path / "k.toml"
    study.write_text('name = "k"\nkind = "run"\nnorms = []\nerror_levels = []\n[base]\n'
                     'problem = { name = "taylor_bar" }\nnodes = { kind = "grid", spacing = 0.64e-3 }\n'
                     'method = { name = "fem", element = "Q1" }\noutputs = { norms = [], vtu = false }\n'
                     'effects = { dynamics = { cfl = 0.9 }, plasticity = { yield_stress = 0.4e9, hardening = 0.1e9 }, '
                     'contact = { point = [0.0, 0.0], normal = [0.0, 1.0] } }\n'
                     '[sweep]\nproduct = { "effects.dynamics.t_end" = [40e-6, 50e-6, 60e-6, 70e-6] }\n')
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "meshverify", "study", str(study), "--out", str(out), "--jobs", "2",
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(out.glob("runs/*/.worker")) and time.monotonic() < deadline:
        time.sleep(0.2)
    workers = [int(p.read_text()) for p in out.glob("runs/*/.worker")]
    assert workers, "no run started"
    t0 = time.monotonic()
    os.kill(proc.pid, getattr(signal, sig))
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err and time.monotonic() - t0 < 10
    time.sleep(0.5)
    for pid in workers:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
