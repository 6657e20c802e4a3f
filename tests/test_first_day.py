"""A new user's first day, round two (issue 28, lists 5 and 6): figures that say what they show, a
hard-case report for users, and a command line that does what its help says.

The figure and report tests render synthetic study folders (nothing solves); the command-line tests
run tiny scenes (a 0.25 grid) in-process, and the broken-pipe test runs the command in a subprocess.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from meshverify.report import figures, render_report
from meshverify.stability.report import render_stability

ROOT = Path(__file__).resolve().parents[1]


# ---- what a figure drew -----------------------------------------------------------------------

def _axes(fig) -> list[dict]:
    """Per axes of a figure: title, labels, the lines {label: (x, y)} and the scatter sets {label: xy}."""
    out = []
    for ax in fig.axes:
        lines = {}
        for k, line in enumerate(ax.get_lines()):
            lines[line.get_label() if not line.get_label().startswith("_") else f"_{k}"] = (
                np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float))
        scatters = {c.get_label(): np.asarray(c.get_offsets(), float) for c in ax.collections}
        out.append({"title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
                    "yscale": ax.get_yscale(), "lines": lines, "scatters": scatters})
    return out


@pytest.fixture
def drawn(monkeypatch) -> dict[str, list[dict]]:
    """{file name: _axes(figure)} of every figure saved through ``report.figures`` while the test runs."""
    seen: dict[str, list[dict]] = {}
    original = figures._save

    def save(fig, path):
        seen[Path(path).name] = _axes(fig)
        return original(fig, path)

    monkeypatch.setattr(figures, "_save", save)
    return seen


# ---- a synthetic timed study: two labels, three levels, memory measured and not ---------------

H = [0.4, 0.2, 0.1]
#: memory each run added (MB) per label and level: 0 MB and one page (0.0039 MB) are no measurement
ADDED = {"a": [0.0, 0.0039, 40.0], "b": [30.0, 0.0, 100.0]}
ERR = {"a": 0.5, "b": 0.05}  # err = C h^2: b's coarsest run (8e-3) is already below the level 1e-2
K = {"a": 1e-4, "b": 3e-4}  # t_solution = k n_dof^1.2


def _row(label: str, k: int) -> dict:
    h = H[k]
    n_dof = h**-2
    t = K[label] * n_dof**1.2
    return {"run_id": f"{label}{k}" + "0" * 18, "label": label, "problem": "poisson_sine", "method": "fem",
            "status": "ok", "error": None, "n_nodes": int(round(n_dof)), "n_dof": n_dof, "h": h,
            "nodes.spacing": h, "err_l2": ERR[label] * h**2, "t_solution": t, "t_verify": 0.1 * t,
            "t_total": 1.2 * t, "peak_rss_mb": 300.0 + ADDED[label][k], "rss_start_mb": 300.0,
            "load_start": 3.5 if (label, k) == ("a", 2) else 0.5, "load_end": 0.5,
            "loaded": (label, k) == ("a", 2), "cpus": 2}


@pytest.fixture
def timed_study(tmp_path: Path) -> Path:
    folder = tmp_path / "timed"
    folder.mkdir()
    study = {"name": "timed", "kind": "run", "description": "Two labels over four levels; rates per norm.",
             "norms": ["l2"], "error_levels": [1e-2, 1e-3], "swept": ["label", "nodes.spacing"],
             "environment": {"python": "3.11", "machine": "test", "packages": {}}}
    (folder / "study.json").write_text(json.dumps(study))
    pd.DataFrame([_row(lab, k) for lab in ("a", "b") for k in range(3)]).to_parquet(folder / "results.parquet")
    return folder


def _headline(md: str) -> dict[str, list[str]]:
    """{label: cells} of the headline table."""
    part = md.split("### Headline: what each accuracy costs")[1].split("\n\n![")[0]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in part.splitlines()
            if line.startswith("| a ") or line.startswith("| b ")]
    return {r[0]: r[1:] for r in rows}


def test_memory_figures_say_memory_and_leave_out_runs_that_measured_no_memory(timed_study, drawn):
    """memory_l2.png is titled by what it plots; 0 MB and a few KiB added are no data point and join
    no Pareto front; the load crosses stand on the time axes only."""
    render_report(timed_study)
    [memory] = drawn["memory_l2.png"]
    assert "memory" in memory["title"] and "vs time" not in memory["title"]
    xs = np.concatenate([x for name, (x, _) in memory["lines"].items() if not name.startswith("_")])
    assert sorted(xs.tolist()) == [30.0, 40.0, 100.0]  # a: 40 MB (not its 0 and 0.0039); b: 30, 100 (not its 0)
    front = memory["scatters"]["Pareto front"]
    assert front[:, 0].min() >= 1.0
    assert "load above the cores" not in memory["scatters"]
    [cost] = drawn["cost_l2.png"]
    assert "time" in cost["title"] and "load above the cores" in cost["scatters"]


def test_the_headline_counts_a_label_already_below_a_level_at_or_below_its_time(timed_study):
    """b's coarsest run (8e-3) is below 1e-2: it counts at its time (2.70e-03 s), marked "at or below",
    and is the fastest there; a, interpolated to 1.09e-02 s, is 4.04 times slower."""
    md = render_report(timed_study)["markdown"].read_text()
    rows = _headline(md)
    t_b = K["b"] * H[0] ** -2.4
    assert rows["b"][0] == f"<= {t_b:.2e} (at or below)" and rows["b"][1] == "1.00"
    t_a = np.sqrt(K["a"] * H[1] ** -2.4 * K["a"] * H[2] ** -2.4)  # halfway in log between 2e-2 and 5e-3
    assert rows["a"][0] == f"{t_a:.2e}" and float(rows["a"][1]) == pytest.approx(t_a / t_b, abs=0.01)
    # memory to 1e-2: a's only measured run (40 MB at 5e-3) bounds it; the 0.0039 MB run is not a point
    assert rows["a"][2] == "<= 4.00e+01 (at or below)"
    assert rows["b"][2] == "<= 3.00e+01 (at or below)"
    assert "at or below" in md.split("### Time to reach an error level")[1]


def test_the_report_counts_the_levels_it_has(timed_study):
    """The description says four levels, the run has three: the report says three."""
    md = render_report(timed_study)["markdown"].read_text()
    summary = md.split("## Summary")[1].split("\n## ")[0]
    assert "three levels (in this run; the study file says four)" in summary
    assert "over four levels;" not in summary
    assert "| refinement levels per label | 3 (h = 4.00e-01 .. 1.00e-01) |" in summary


def test_a_taylor_history_puts_energies_step_impulse_length_and_radius_on_their_own_axes(tmp_path, drawn):
    t = np.linspace(0.0, 1e-5, 51)
    history = {"t": t, "kinetic": 1.0 - t / 1e-5, "strain": 0.1 * t / 1e-5, "elastic_energy": 0.1 * t / 1e-5,
               "plastic_dissipation": 0.8 * t / 1e-5, "external_work": 0 * t, "boundary_work": 0 * t,
               "constraint_work": 0.1 * t / 1e-5, "balance": 1e-3 * t / 1e-5, "impulse": 0.03 * t / 1e-5,
               "dt": np.full_like(t, 4e-8), "length": 0.0254 - 2e-3 * t / 1e-5, "radius": 3.8e-3 + 1e-3 * t / 1e-5}
    figures.history_figure(history, tmp_path / "history.png", "taylor_bar (rkpm)")
    axes = drawn["history.png"]
    by_channel = {}
    for ax in axes:
        for name in ax["lines"]:
            by_channel[name] = ax
    for own in ("dt", "impulse", "length", "radius"):
        ax = next(a for a in axes if a["ylabel"] == own)
        assert len(ax["lines"]) == 1, f"{own} shares its axes: {list(ax['lines'])}"
    energy = next(a for a in axes if a["ylabel"] == "energy")
    assert {"kinetic", "plastic_dissipation", "elastic_energy", "constraint_work", "balance"} <= set(energy["lines"])
    assert not {"dt", "impulse", "length", "radius"} & set(energy["lines"])
    assert len(axes) == 5  # energies, dt, impulse, length, radius (the all-zero works are left out)


# ---- the hard-case report ----------------------------------------------------------------------

def test_a_hard_case_report_has_user_headings_and_explains_its_labels(tmp_path):
    out = tmp_path / "hard"
    methods = {"fem-P1": {"name": "fem", "element": "P1", "solver": "auto", "intorder": 0},
               "rkpm-scni-q-a2": {"name": "rkpm", "basis": 2, "support": 2.0, "support_kind": "uniform",
                                  "window": "cubic_bspline", "integration": "scni"}}
    rows = []
    for label, method in methods.items():
        for level in ("0.3", "0.4999"):
            run_dir = f"runs/{label}-{level}"
            (out / run_dir).mkdir(parents=True)
            (out / run_dir / "result.json").write_text(json.dumps({"status": "ok", "scene": {"method": method}}))
            rows.append({"case": "synthetic", "label": label, "level": level, "tag": "", "verdict": "PASS",
                         "value": 1.5, "measure": "factor", "bound": 10.0, "message": "factor 1.5",
                         "status": "ok", "error": None, "run_id": label + level, "run_dir": run_dir, "kind": "run",
                         "inputs": json.dumps([{"kind": "run", "run": run_dir}])})
    refused = {"name": "rkpm", "integration": "dni", "basis": 1, "support": 3.0}  # refused at load: no record
    rows.append({"case": "synthetic", "label": "rkpm-dni-a3", "level": "0.3", "tag": "", "verdict": "DIAGNOSED",
                 "value": np.nan, "measure": "factor", "bound": np.nan, "message": "refused", "status": "failed",
                 "error": "refused", "run_id": "x", "run_dir": "", "kind": "run",
                 "inputs": json.dumps([{"kind": "run", "scene": {"method": refused}}])})
    pd.DataFrame(rows).to_parquet(out / "results.parquet")
    meta = {"name": "synthetic", "seconds": 1.0, "command": "meshverify stability --out hard", "version": "0",
            "created": "", "environment": {},
            "cases": [{"name": "synthetic", "title": "Synthetic", "hard": "nothing", "knob": "nu",
                       "levels": ["0.3", "0.4999"], "criterion": "factor <= 10", "n_runs": 5, "seconds": 1.0,
                       "measure": "factor", "log_value": True}]}
    (out / "stability.json").write_text(json.dumps(meta))
    md = render_stability(out)["markdown"].read_text()
    assert "(summary for the README)" not in md and "README" not in md
    legend = md.split("### What the labels mean")[1].split("\n#")[0]
    assert "| rkpm-scni-q-a2 | RKPM | scni integration | quadratic, cubic_bspline window | 2 x spacing |" in legend
    assert "| fem-P1 | FEM (scikit-fem reference) | Galerkin, element P1 | linear (P1 triangles) | one element |" \
        in legend
    # the refused scene wrote no window: the method's default fills it in
    assert "| rkpm-dni-a3 | RKPM | dni integration | linear, cubic_bspline window | 3 x spacing |" in legend


# ---- the command line -----------------------------------------------------------------------------

def _scene(write_scene, **method) -> Path:
    return write_scene({"name": "first_day", "problem": {"name": "poisson_sine"},
                        "nodes": {"kind": "grid", "spacing": 0.25}, "method": method, "outputs": {"vtu": False}})


def test_quiet_prints_errors_only_and_notes_carry_no_raw_dicts(write_scene, cli):
    code, out, err = cli("run", "-q", _scene(write_scene, name="fem", element="P1"))
    assert code == 0 and out == "" and err == ""
    code, out, err = cli("run", "-q", _scene(write_scene, name="rkpm", integration="scni", basis=2, support=1.2))
    assert code == 1 and out == "" and err.startswith("error: run failed") and "RK moment" in err
    code, out, _ = cli("run", _scene(write_scene, name="rkpm", integration="scni"))
    notes = [line for line in out.splitlines() if line.startswith("note")]
    assert code == 0 and any("integration scni" in n for n in notes), out
    assert not any("{" in n or "}" in n for n in notes), notes


class _ClosedPipe:
    """A standard output whose reader has gone."""

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self) -> None:
        raise BrokenPipeError(32, "Broken pipe")

    def fileno(self) -> int:
        raise OSError("no file descriptor")


@pytest.mark.parametrize("command", ["schema", "methods"])
def test_a_broken_pipe_ends_quietly(command, monkeypatch, capsys):
    from meshverify.cli import main

    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main([command]) in (0, 141)
    monkeypatch.undo()
    assert "Traceback" not in capsys.readouterr().err
    # and as `meshverify COMMAND | head` does it: the reader closes before the command writes
    proc = subprocess.Popen([sys.executable, "-m", "meshverify", command], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=ROOT)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) in (0, 141) and "Traceback" not in err and "BrokenPipe" not in err, err


def test_report_check_labels_the_hashes_it_prints(tmp_path, cli):
    folder = tmp_path / "patch"
    shutil.copytree(ROOT / "reports" / "patch_tests", folder,
                    ignore=shutil.ignore_patterns("figures", "report.md", "index.html"))
    record_path = sorted((folder / "runs").glob("*/result.json"))[0]
    record = json.loads(record_path.read_text())
    record["code"]["code"], record["code"]["key"] = "deadbeefdeadbeef", "0" * 16
    record_path.write_text(json.dumps(record))
    code, out, _ = cli("report", folder, "--check")
    [line] = [x for x in out.splitlines() if x.startswith("stale") and record_path.parent.name in x]
    assert code == 1 and "record: computed by code deadbeefdeadbeef" in line and "installed:" in line
    installed = line.split("installed:")[1]
    assert "deadbeef" not in installed and any(len(w) >= 8 for w in installed.split())


def test_patch_prints_its_tolerance_counts_and_basis(cli):
    code, out, _ = cli("patch", "--nodes", "grid", "--spacing", "0.25")
    rows = [line for line in out.splitlines() if line.startswith(("patch_linear ", "patch_quadratic "))]
    quadratic = [r for r in rows if r.startswith("patch_quadratic") and " rkpm " in r]
    assert code == 0 and quadratic and all(" quadratic " in r for r in quadratic)
    assert all(" linear " in r for r in rows if r.startswith("patch_linear"))
    assert "both below 1e-10" in out
    for problem in ("patch_linear", "patch_quadratic"):
        mine = [r for r in rows if r.startswith(problem + " ")]
        passed = sum(r.endswith("PASS") for r in mine)
        assert f"{problem}: {passed} of {len(mine)} pass, {len(mine) - passed} FAIL" in out
    assert f"in all: {sum(r.endswith('PASS') for r in rows)} pass" in out


def test_junit_names_runs_by_label_and_h(tmp_path, cli):
    study = tmp_path / "s.toml"
    study.write_text('''name = "named"
description = "two levels"
duration = "seconds"
norms = ["l2"]
[base]
problem = { name = "poisson_sine" }
nodes = { kind = "grid", spacing = 0.25 }
outputs = { norms = ["l2"], vtu = false }
[sweep]
methods = [{ name = "fem", element = "P1" }]
product = { "nodes.spacing" = [0.25, 0.125] }
''')
    code, _, _ = cli("study", study, "--out", tmp_path / "out", "--no-report", "--no-progress",
                     "--junit", tmp_path / "study.xml")
    cases = ET.parse(tmp_path / "study.xml").getroot().find("testsuite").findall("testcase")
    runs = sorted((c.get("classname"), c.get("name")) for c in cases if c.get("name").startswith("run"))
    assert code == 0 and runs == [("named.fem-P1", "run h=0.125"), ("named.fem-P1", "run h=0.25")]
