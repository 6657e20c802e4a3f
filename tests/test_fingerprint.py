"""Runs keyed on what computed them (issue 11, item 1; issue 22, item 5): a record carries the hash of
the modules its scene uses (the static import closure of the runner, the method, the problem, the
integration scheme and the effects) and the library versions; a record computed by other code is not
reused, `meshverify report --check` lists it as stale, and a stub record is never trusted. Edits are
made in copies of the packages (``roots``), never in the installed tree."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from meshverify import fingerprint
from meshverify.fingerprint import code_fingerprint, entry_modules, import_closure, installed_roots, source_hash
from meshverify.loader import load_scene
from meshverify.stability import get_case
from meshverify.stability.suite import judge_source
from meshverify.studies import run_study, stale_runs, study_from_dict

ROOT = Path(__file__).parent.parent
TINY = {"name": "tiny", "description": "two FEM runs", "duration": "seconds", "norms": ["l2"],
        "base": {"problem": {"name": "poisson_sine"}, "method": {"name": "fem"}, "outputs": {"vtu": False}},
        "sweep": {"product": {"nodes.spacing": [0.5, 0.25]}}}

#: one shipped scene per method family and analysis
SCENES = {name: load_scene(ROOT / "scenes" / f"{name}.toml") for name in (
    "fem/poisson_sine", "fem/cooks_membrane", "taylor_bar/fem", "rkpm/poisson_sine", "rkpm/cooks_membrane",
    "taylor_bar/rkpm_dni", "sph/oscillating_plate_tl", "pd/plate_tension_lps")}


def _copy(tmp_path: Path, name: str) -> Path:
    """A copy of the installed meshverify and fem_reference packages under tmp_path/name."""
    out = tmp_path / name
    for root in installed_roots():
        for package in ("meshverify", "fem_reference"):
            if (root / package).is_dir():
                shutil.copytree(root / package, out / package, ignore=shutil.ignore_patterns("__pycache__"))
    return out


def _edit(root: Path, rel: str) -> None:
    path = root / rel
    path.write_text(path.read_text() + "\n# an edit\n")


def _codes(root: Path) -> dict[str, str]:
    return {name: code_fingerprint(scene, roots=(root,))["code"] for name, scene in SCENES.items()}


@pytest.fixture(scope="module")
def copies(tmp_path_factory):
    """The installed packages copied as they are ("same"), with unused modules added ("unused"), with
    rk/explicit.py edited ("rk_explicit"), with the Cook's membrane problem edited ("problem")."""
    tmp = tmp_path_factory.mktemp("packages")
    roots = {name: _copy(tmp, name) for name in ("same", "unused", "rk_explicit", "problem")}
    for rel in ("meshverify/unused_new_module.py", "meshverify/rk/unused_new_module.py",
                "fem_reference/unused_new_module.py"):
        (roots["unused"] / rel).write_text('"""Imported by nothing."""\nimport numpy\n')
    _edit(roots["rk_explicit"], "meshverify/rk/explicit.py")
    _edit(roots["problem"], "meshverify/problems/cooks_membrane.py")
    return {name: _codes(root) for name, root in roots.items()}


def test_the_fingerprint_hashes_the_modules_of_the_scene_and_the_libraries():
    fp = code_fingerprint(SCENES["rkpm/poisson_sine"])
    assert len(fp["code"]) == 16 and len(fp["key"]) == 16
    assert {"numpy", "scipy", "scikit-fem", "numba"} <= set(fp["dependencies"])
    files = import_closure(entry_modules(SCENES["rkpm/poisson_sine"]))
    assert fp["modules"] == len(files)
    assert {"meshverify/run.py", "meshverify/rk/method.py", "meshverify/problems/poisson_sine.py",
            "meshverify/integration/scni.py"} <= set(files)
    assert not {"meshverify/integration/mscni.py", "meshverify/sph/method.py", "fem_reference/__init__.py",
                "meshverify/fingerprint.py", "meshverify/cli.py", "meshverify/__init__.py"} & set(files)
    fem = import_closure(entry_modules(SCENES["fem/poisson_sine"]))
    assert "fem_reference/solver.py" in fem and "meshverify/rk/method.py" not in fem
    # without a scene: the runner's modules alone, which every run's closure holds
    runner = import_closure(entry_modules())
    assert code_fingerprint()["modules"] == len(runner) and set(runner) < set(files) and set(runner) < set(fem)


def test_the_closure_follows_static_imports_and_leaves_out_type_checking_registration_and_not_run(tmp_path):
    pkg = tmp_path / "a" / "meshverify"
    for rel, text in {
        "__init__.py": "from .api import run\n",
        "api.py": "",
        "run.py": ("from typing import TYPE_CHECKING\nfrom importlib import import_module\n"
                   "import meshverify.plain\nfrom .pkg import sub, NAME\nfrom .pkg.inner import helper\n"
                   "if TYPE_CHECKING:\n    from .hint import Hint\nelse:\n    from . import otherwise\n"
                   "import_module('meshverify.registered')\n\n"
                   "def solve():\n    from .lazy import f\n    from .report import figure\n    return f\n"),
        "plain.py": "", "hint.py": "", "otherwise.py": "", "registered.py": "", "unused.py": "", "lazy.py": "",
        "deep.py": "", "pkg/__init__.py": "NAME = 1\n", "pkg/sub.py": "",
        "pkg/inner.py": "def helper():\n    from ..deep import x\n",
        "report/__init__.py": "", "report/figure.py": "import meshverify.unused\n",
    }.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text)
    a = tmp_path / "a"
    assert import_closure(["meshverify.run"], roots=(a,)) == [
        "meshverify/deep.py", "meshverify/lazy.py", "meshverify/otherwise.py", "meshverify/pkg/__init__.py",
        "meshverify/pkg/inner.py", "meshverify/pkg/sub.py", "meshverify/plain.py", "meshverify/run.py"]
    b, c = tmp_path / "b", tmp_path / "c"
    shutil.copytree(a, b)
    shutil.copytree(a, c)
    (b / "meshverify" / "pkg" / "inner.py").write_text("def helper():\n    from ..deep import y\n")
    for rel in ("hint.py", "registered.py", "unused.py", "api.py", "__init__.py", "report/figure.py"):
        (c / "meshverify" / rel).write_text("# edited\n")
    (c / "meshverify" / "new.py").write_text("")
    assert source_hash(["meshverify.run"], roots=(b,)) != source_hash(["meshverify.run"], roots=(a,))
    assert source_hash(["meshverify.run"], roots=(c,)) == source_hash(["meshverify.run"], roots=(a,))


def test_a_copy_of_the_packages_has_the_installed_fingerprints(copies):
    assert copies["same"] == {name: code_fingerprint(scene)["code"] for name, scene in SCENES.items()}


def test_a_module_nothing_imports_changes_no_fingerprint(copies):
    assert copies["unused"] == copies["same"]


def test_an_rk_explicit_edit_changes_only_rkpm_fingerprints(copies):
    changed = {n for n in SCENES if copies["rk_explicit"][n] != copies["same"][n]}
    # rk/method.py imports rk/explicit.py inside its solve, so static RKPM runs count it too
    assert changed == {"rkpm/poisson_sine", "rkpm/cooks_membrane", "taylor_bar/rkpm_dni"}


def test_a_problem_edit_changes_only_the_fingerprints_of_that_problem(copies):
    changed = {n for n in SCENES if copies["problem"][n] != copies["same"][n]}
    assert changed == {"fem/cooks_membrane", "rkpm/cooks_membrane"}


def test_a_judge_edit_changes_the_fingerprint_of_that_case_and_a_verdict_edit_of_every_case(tmp_path):
    scale, cfl = get_case("scale"), get_case("explicit_cfl")
    same, case, verdict = _copy(tmp_path, "same"), _copy(tmp_path, "case"), _copy(tmp_path, "verdict")
    _edit(case, "meshverify/stability/cases/c5_scale.py")
    _edit(verdict, "meshverify/stability/verdict.py")
    assert judge_source(scale, (same,)) == judge_source(scale) and judge_source(cfl, (same,)) == judge_source(cfl)
    assert judge_source(scale, (case,)) != judge_source(scale) and judge_source(cfl, (case,)) == judge_source(cfl)
    assert judge_source(scale, (verdict,)) != judge_source(scale) and judge_source(cfl, (verdict,)) != judge_source(cfl)
    # the judge's modules are not a run's: a judge edit stales no run
    assert _codes(case) == _codes(same)


def test_a_record_of_other_code_is_stale_and_recomputed(tmp_path, cli):
    study = study_from_dict(TINY)
    first = run_study(study, tmp_path, progress=False)
    expected = {code_fingerprint(run.scene)["key"] for run in study.runs}
    assert first["ran"] == 2 and len(expected) == 1 and set(first["table"]["code"]) == expected
    code, out, _ = cli("report", tmp_path, "--check")
    assert code == 0 and "2 runs current, 0 stale" in out
    assert run_study(study, tmp_path, progress=False)["cached"] == 2

    # one record as if computed by an older version of the code, one replaced by a stub
    path = tmp_path / "runs" / study.runs[0].key / "result.json"
    record = json.loads(path.read_text())
    record["code"] = {**record["code"], "key": "0" * 16, "code": "older"}
    path.write_text(json.dumps(record))
    (tmp_path / "runs" / study.runs[1].key / "result.json").write_text(json.dumps({"version": "0.1.0",
                                                                                   "status": "ok"}))
    res = stale_runs(tmp_path)
    assert [r for r, _ in res["stale"]] == [study.runs[0].key, study.runs[1].key]
    assert "computed by code older" in res["stale"][0][1] and "no well-formed" in res["stale"][1][1]
    code, out, _ = cli("report", tmp_path, "--check")
    assert code == 1 and "0 runs current, 2 stale" in out

    again = run_study(study, tmp_path, progress=False)
    assert (again["ran"], again["cached"]) == (2, 0)  # both recomputed, in place
    assert stale_runs(tmp_path)["stale"] == []


def test_a_study_goes_stale_only_for_the_runs_whose_modules_changed(tmp_path, monkeypatch):
    """The installed tree as a copy with rk/explicit.py edited: of a FEM and an RKPM run, only the
    RKPM one is stale and only it is recomputed. (The runs are fingerprinted on a copy too, so an edit
    of the work tree while the test runs changes nothing.)"""
    study = study_from_dict({**TINY, "sweep": {"methods": [{"name": "fem"}, {"name": "rkpm", "integration": "scni"}],
                                              "product": {"nodes.spacing": [0.25]}}})
    same, edited = _copy(tmp_path, "same"), _copy(tmp_path, "edited")
    monkeypatch.setattr(fingerprint, "installed_roots", lambda: (same,))
    run_study(study, tmp_path / "study", progress=False)
    assert len(stale_runs(tmp_path / "study")["current"]) == 2
    _edit(edited, "meshverify/rk/explicit.py")
    monkeypatch.setattr(fingerprint, "installed_roots", lambda: (edited,))
    res = stale_runs(tmp_path / "study")
    fem, rkpm = (r.key for r in study.runs)
    assert res["current"] == [fem] and [r for r, _ in res["stale"]] == [rkpm]
    assert "the modules it uses are now" in res["stale"][0][1]
    again = run_study(study, tmp_path / "study", progress=False)
    assert (again["ran"], again["cached"]) == (1, 1)


def test_a_suite_folder_is_checked_verdict_by_verdict_with_the_judge_and_the_runs(tmp_path, cli, monkeypatch):
    """`meshverify report --check` on a hard-case suite folder: every verdict current (exit 0); the
    judge of one case edited stales that case's verdicts only; a method's module edited stales the
    verdicts whose runs (or refused scenes) use it only; a tampered run record stales its verdicts."""
    from meshverify.stability.suite import run_suite, stale_verdicts

    same = _copy(tmp_path, "same")  # runs fingerprinted on a copy: a work-tree edit meanwhile changes nothing
    monkeypatch.setattr(fingerprint, "installed_roots", lambda: (same,))
    out = tmp_path / "suite"
    table = run_suite(out, cases=["scale", "explicit_cfl"], methods=["fem-P1", "pd-bond"], quick=True,
                      progress=False, log=lambda s: None)
    cases = table["case"].tolist()
    code, text, _ = cli("report", out, "--check")
    assert code == 0 and f"{len(table)} verdicts current, 0 stale" in text

    judge = _copy(tmp_path, "judge")
    _edit(judge, "meshverify/stability/cases/c5_scale.py")
    monkeypatch.setattr(fingerprint, "installed_roots", lambda: (judge,))
    res = stale_verdicts(out)
    assert len(res["current"]) == cases.count("explicit_cfl") and len(res["stale"]) == cases.count("scale")
    assert all(v.startswith("scale/") and "the judge's modules are now" in why for v, why in res["stale"])
    code, text, _ = cli("report", out, "--check")
    assert code == 1 and f"{cases.count('explicit_cfl')} verdicts current, {cases.count('scale')} stale" in text

    model = _copy(tmp_path, "model")
    _edit(model, "meshverify/pd/pmb.py")  # the bond-based model: pd-bond runs, also the one refused at load
    monkeypatch.setattr(fingerprint, "installed_roots", lambda: (model,))
    res = stale_verdicts(out)
    pd_bond = [f"explicit_cfl/pd-bond/{level}" for level in table[table["label"] == "pd-bond"]["level"]]
    assert len(pd_bond) == 2 and sorted(v for v, _ in res["stale"]) == sorted(pd_bond)

    monkeypatch.setattr(fingerprint, "installed_roots", lambda: (same,))
    run = table[(table["case"] == "scale") & table["run_dir"].notna()]["run_dir"].iloc[0]
    path = out / run / "result.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "code": {"code": "older", "key": "0" * 16}}))
    res = stale_verdicts(out)
    assert [v for v, _ in res["stale"]] == [f"scale/fem-P1/{table[table['run_dir'] == run]['level'].iloc[0]}"]
    assert f"run {run}: computed by code older" in res["stale"][0][1]
