"""A hypothesis fuzz of scene tables (issue 15, "what must hold"): random keys, types and values drawn
from the schema (and beside it) never give a traceback, a hang or a NaN in result.json; an input
error (exit 2) writes nothing, a run (exit 0 or 1) writes strict JSON whose status says which."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshverify.effects import EFFECTS
from meshverify.methods import available_methods
from meshverify.problems import available

PROBLEMS = sorted(available())
METHODS = sorted(available_methods())

weird_numbers = st.sampled_from([0.0, -1.0, 1e-300, 1e300, math.nan, math.inf, -math.inf, 2**63, -0.0, 0.5, 3])
values = st.one_of(weird_numbers, st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10**6),
                   st.booleans(), st.text(max_size=12), st.lists(weird_numbers, max_size=3),
                   st.dictionaries(st.text(max_size=5), weird_numbers, max_size=2))


def _method_keys(name: str) -> list[str]:
    return sorted(available_methods()[name].schema())


@st.composite
def scenes(draw):
    problem = draw(st.sampled_from(PROBLEMS + ["no_such_problem"]))
    method = draw(st.sampled_from(METHODS))
    cls = available().get(problem)
    scene = {"name": "fuzz", "problem": {"name": problem}, "method": {"name": method},
             # spacings the domain of most problems can take: runs stay small
             "nodes": {"spacing": draw(st.sampled_from([0.25, 0.5, 1.0, 2.0, 4.0, 0.0, -1.0, math.nan, "a"]))},
             "outputs": {"vtu": draw(st.booleans())}}
    if cls is not None and cls.parameters and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(cls.parameters)))
        scene["problem"][key] = draw(values)
    if draw(st.booleans()):
        scene["method"][draw(st.sampled_from(_method_keys(method) + ["unknown_key"]))] = draw(values)
    if draw(st.booleans()):
        scene["nodes"]["kind"] = draw(st.sampled_from(["grid", "perturbed", "random", "file", "hexagonal"]))
    if draw(st.booleans()):
        effect = draw(st.sampled_from(sorted(EFFECTS)))
        params = sorted(EFFECTS[effect].params)
        table = {draw(st.sampled_from(params)): draw(values)} if params and draw(st.booleans()) else {}
        scene["effects"] = {effect: table if table or draw(st.booleans()) else draw(st.booleans())}
    if draw(st.booleans()):
        scene["material"] = {draw(st.sampled_from(["E", "nu", "rho", "plane", "thickness", "G"])): draw(values)}
    return scene


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{ " + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + " }"


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(scene=scenes())
def test_no_scene_table_gives_a_traceback_or_a_nan(tmp_path_factory, monkeypatch, capsys, scene):
    from meshverify.cli import main

    # bound every run: a fuzzed scene must not take the machine (the limits are part of what is tested)
    monkeypatch.setenv("MESHVERIFY_MAX_MEMORY_GB", "0.5")
    monkeypatch.setenv("MESHVERIFY_MAX_STEPS", "3000")
    folder = tmp_path_factory.mktemp("fuzz")
    lines = []
    for table, body in scene.items():
        if isinstance(body, dict):
            lines.append(f"[{table}]")
            lines += [f"{json.dumps(k)} = {_toml(v)}" for k, v in body.items()]
        else:
            lines.insert(0, f"{table} = {_toml(body)}")
    path = folder / "s.toml"
    path.write_text("\n".join(lines) + "\n")
    out = folder / "out"
    try:
        code = main(["run", str(path), "--out", str(out), "-q"])
    except SystemExit as exc:  # argparse only: the scene comes from the file
        code = exc.code
    err = capsys.readouterr().err
    assert code in (0, 1, 2) and "Traceback" not in err, (scene, err)
    if code == 2:
        assert not (out / "result.json").exists(), scene
        return

    def refuse(token):
        raise AssertionError(f"{token} in result.json of {scene}")

    record = json.loads((out / "result.json").read_text(), parse_constant=refuse)
    assert record["status"] == ("ok" if code == 0 else "failed"), (scene, record.get("error"))
