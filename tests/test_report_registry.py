"""Report sections are registered: one module each with one register_section line, rendered in
their order for the kinds they serve; a section added at run time appears where its order puts it
and leaves the registry as it was once removed. Synthetic study folders, no solver runs."""

from __future__ import annotations

import json
from importlib import import_module
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

from meshverify.errors import SceneError
from meshverify.report import ReportContext, register_section, render_report, sections_for, tables, unregister_section
from meshverify.report.sections import _BUILTIN, SECTIONS, study_kinds


def _write(folder: Path, study: dict, rows: list[dict]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "study.json").write_text(json.dumps(study))
    pd.DataFrame(rows).to_parquet(folder / "results.parquet", index=False)
    return folder


def _quantity_study(folder: Path) -> Path:
    """Two labels, one level each, a quantity by its value: Summary, Quantities, Environment, no figure."""
    rows = [{"label": label, "status": "ok", "h": 0.1, "q_tip_value": v} for label, v in (("a", 1.0), ("b", 2.0))]
    return _write(folder, {"name": "q", "kind": "run", "norms": []}, rows)


def _registered() -> dict:
    """The registry once the builtin sections are loaded."""
    sections_for("run")
    return dict(SECTIONS)


@pytest.fixture
def registry():
    """A test that registers sections takes them out again: the registry is then as it was."""
    before = _registered()
    yield
    assert _registered() == before


def _headings(md: str) -> list[str]:
    return [line.lstrip("#").strip() for line in md.splitlines() if line.startswith("## ")]


def test_each_builtin_module_registers_its_section():
    for name in _BUILTIN:
        module = import_module(f"meshverify.report.sections.{name}")
        assert SECTIONS[name].render is module.render, name
    run = [s.name for s in sections_for("run")]
    assert run[0] == "summary" and run[-2:] == ["failures", "environment"]
    assert [s.order for s in sections_for("run")] == sorted(s.order for s in sections_for("run"))
    assert [s.name for s in sections_for("patch")] == ["summary", "patch", "failures", "environment"]
    assert [s.name for s in sections_for("modes")] == ["summary", "modes", "failures", "environment"]
    assert study_kinds() == ["run", "patch", "modes"]


def test_a_section_registered_at_run_time_is_rendered_in_its_order(tmp_path: Path, registry):
    seen: list[ReportContext] = []

    def early(ctx: ReportContext) -> None:
        seen.append(ctx)
        ctx.doc.heading("Early section")
        ctx.doc.para(f"{len(ctx.ok)} ok runs in {ctx.out.name}, kind {ctx.kind}.")

    def late(ctx: ReportContext) -> None:
        ctx.doc.heading("Late section")
        ctx.note("late: a note from a registered section")

    register_section("early", early, kinds=("run",), order=5)
    register_section("late", late, kinds=("run", "patch"), order=35)
    try:
        res = render_report(_quantity_study(tmp_path / "study"))
        md = res["markdown"].read_text(encoding="utf-8")
        assert _headings(md) == ["Summary", "Early section", "Quantities of interest", "Late section", "Environment"]
        assert "2 ok runs in study, kind run." in md
        assert "late: a note from a registered section" in res["notes"]
        assert "Late section" in res["html"].read_text(encoding="utf-8")
        assert res["figures"] == [] and seen[0].study["name"] == "q"
        assert seen[0].figdir == tmp_path / "study" / "figures"
    finally:
        unregister_section("early")
        unregister_section("late")
    md = render_report(_quantity_study(tmp_path / "again"))["markdown"].read_text(encoding="utf-8")
    assert _headings(md) == ["Summary", "Quantities of interest", "Environment"]


def test_a_section_gives_a_new_study_kind_its_report(tmp_path: Path, registry):
    folder = _write(tmp_path / "custom", {"name": "c", "kind": "custom"}, [{"label": "a", "status": "ok"}])
    unknown = 'unknown study kind "custom" (known: run, patch, modes): only the summary is shown'
    assert unknown in render_report(folder)["notes"]
    register_section("custom", lambda ctx: ctx.doc.heading("Custom kind"), kinds=("custom",), order=10)
    try:
        res = render_report(folder)
        assert _headings(res["markdown"].read_text(encoding="utf-8")) == ["Summary", "Custom kind", "Environment"]
        assert not any("unknown study kind" in n for n in res["notes"])
        assert study_kinds() == ["run", "patch", "modes", "custom"]
    finally:
        unregister_section("custom")


def test_a_section_that_raises_is_a_note_and_the_rest_is_rendered(tmp_path: Path, registry):
    def broken(ctx: ReportContext) -> None:
        raise KeyError("no such column")

    register_section("broken", broken, kinds=None, order=1)
    try:
        res = render_report(_quantity_study(tmp_path / "study"))
    finally:
        unregister_section("broken")
    assert "section broken could not be rendered: KeyError: 'no such column'" in res["notes"]
    assert _headings(res["markdown"].read_text(encoding="utf-8"))[-2:] == ["Quantities of interest", "Environment"]


def test_a_second_registration_replaces_the_first(registry):
    register_section("twice", lambda ctx: None, kinds=("run",), order=12)
    try:
        register_section("twice", lambda ctx: None, kinds=("patch",), order=12)
        assert "twice" not in [s.name for s in sections_for("run")]
        assert "twice" in [s.name for s in sections_for("patch")]
    finally:
        assert unregister_section("twice") is not None
    assert unregister_section("twice") is None


@pytest.fixture
def methods(monkeypatch: pytest.MonkeyPatch):
    """A method registry of two: "ref-m" flagged as a reference, "other" not; any other name unknown."""
    known = {"ref-m": SimpleNamespace(reference=True), "other": SimpleNamespace()}

    def get_method(name: str):
        if name not in known:
            raise SceneError("method.name", name, sorted(known), "is an unknown method")
        return known[name]

    monkeypatch.setattr(tables, "get_method", get_method)


def test_the_reference_is_the_method_flagged_so_never_a_name(tmp_path: Path, methods):
    assert tables.is_reference("ref-m") and not tables.is_reference("other")
    assert not tables.is_reference("fem") and not tables.is_reference(None)  # not installed here: no reference
    rows = [{"label": label, "method": method, "status": "ok", "h": 0.1, "q_L_value": v, "q_L_rel_error": e}
            for label, method, v, e in (("zz-ref", "ref-m", 2.0, 0.01), ("fem-P1", "fem", 2.2, 0.1),
                                        ("other", "other", 1.9, 0.05))]
    md = render_report(_write(tmp_path / "study", {"name": "r", "kind": "run", "norms": []}, rows))["markdown"]
    md = md.read_text(encoding="utf-8")
    assert "### Against the FEM reference (zz-ref) at the same h" in md
    assert "| fem-P1 | 1.00e-01 | +10.00 % |" in md and "| other | 1.00e-01 | -5.00 % |" in md


def test_the_reference_transient_is_the_reference_methods(tmp_path: Path, methods):
    rows, folder = [], tmp_path / "explicit"
    for label, method in (("zz-ref", "ref-m"), ("fem-P1", "fem")):
        for h in (0.2, 0.1):
            run_id = f"{label}-{h:g}"
            (folder / "runs" / run_id).mkdir(parents=True)
            history = {"t": [0.0, 1.0, 2.0], "tip": [0.0, h, 2 * h]}
            (folder / "runs" / run_id / "result.json").write_text(json.dumps({"history": history}))
            rows.append({"run_id": run_id, "label": label, "method": method, "status": "ok", "h": h})
    md = render_report(_write(folder, {"name": "e", "kind": "run", "norms": []}, rows))["markdown"]
    assert "grey dashed in every other panel: zz-ref h = 1.00e-01 (reference)" in md.read_text(encoding="utf-8")
