"""Shared test helpers: write scenes as TOML, run the CLI in-process."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from meshverify.cli import main


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(scene: dict) -> str:
    """Serialise a scene dict (top-level scalars, then one [table] per dict)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in scene.items() if not isinstance(v, dict)]
    for k, v in scene.items():
        if isinstance(v, dict):
            lines.append(f"\n[{k}]")
            lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


BASE_SCENE = {
    "name": "base",
    "problem": {"name": "timoshenko_beam"},
    "material": {"E": 3.0e7, "nu": 0.3, "plane": "stress"},
    "nodes": {"kind": "grid", "spacing": 3.0},
    "method": {"name": "fem", "element": "P1"},
}


@pytest.fixture
def base_scene() -> dict:
    return copy.deepcopy(BASE_SCENE)


@pytest.fixture
def write_scene(tmp_path):
    def _write(scene: dict, name: str = "scene.toml") -> Path:
        path = tmp_path / name
        path.write_text(to_toml(scene))
        return path

    return _write


@pytest.fixture
def cli(capsys):
    """Run `meshverify ARGS...` in-process; returns (exit code, stdout, stderr)."""

    def _run(*args: str):
        code = main([str(a) for a in args])
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return _run
