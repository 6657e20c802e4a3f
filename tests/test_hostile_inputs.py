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
