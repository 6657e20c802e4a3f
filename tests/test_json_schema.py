"""`meshverify schema` (issue 16, item 6): the JSON Schema that editors use accepts every shipped
scene and study and rejects what the loader rejects for the same reason (unknown keys, choices,
bounds, types)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import jsonschema
import pytest

from meshverify.json_schema import scene_schema, study_schema

ROOT = Path(__file__).parent.parent
SCENES = sorted((ROOT / "scenes").glob("*/*.toml"))
STUDIES = sorted((ROOT / "studies").glob("*.toml"))


@pytest.fixture(scope="module")
def scene_validator():
    schema = scene_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("path", SCENES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_shipped_scene_is_valid(scene_validator, path):
    errors = [e.message for e in scene_validator.iter_errors(tomllib.loads(path.read_text()))]
    assert errors == []


def test_every_shipped_study_is_valid():
    schema = study_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    assert len(STUDIES) >= 10
    for path in STUDIES:
        assert [e.message for e in validator.iter_errors(tomllib.loads(path.read_text()))] == [], path


@pytest.mark.parametrize(("change", "fragment"), [
    (lambda s: s["method"].update(integration="scnii"), "'scnii' is not one of"),
    (lambda s: s["method"].update(suport=2.0), "'suport' was unexpected"),
    (lambda s: s["nodes"].update(spacing=-1.0), "-1.0 is less than or equal to the minimum of 0.0"),
    (lambda s: s.update(outputs={"norms": ["linf"]}), "'linf' is not one of"),
    (lambda s: s["problem"].update(name="poisson_sinus"), "'poisson_sinus' is not one of"),
    (lambda s: s.update(effects={"gravity": {"g": "down"}}), "is not valid under any of the given schemas"),
    (lambda s: s.pop("nodes"), "'nodes' is a required property"),
])
def test_what_the_loader_refuses_the_schema_refuses(scene_validator, change, fragment):
    scene = tomllib.loads((ROOT / "scenes" / "rkpm" / "poisson_sine.toml").read_text())
    change(scene)
    messages = [e.message for e in scene_validator.iter_errors(scene)]
    messages += [c.message for e in scene_validator.iter_errors(scene) for c in (e.context or [])]
    assert any(fragment in m for m in messages), messages


def test_the_command_prints_the_schema(cli, tmp_path):
    code, out, _ = cli("schema")
    assert code == 0 and json.loads(out)["title"] == "meshverify scene"
    assert cli("schema", "--study", "--out", tmp_path / "s.json")[0] == 0
    assert json.loads((tmp_path / "s.json").read_text())["title"] == "meshverify study"
