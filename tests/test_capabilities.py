"""Capabilities are checked when a scene loads: every registered method against every registered
problem, at defaults, either validates and runs to finite quantities, or is refused at load with a
message that names the key and the methods that would work. No pair may reach ``status = "ok"``
with a NaN or a missing quantity (issue 10, item 1; issue 13, case 9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshverify.errors import MeshverifyError, SceneError
from meshverify.loader import scene_from_dict
from meshverify.methods import available_methods
from meshverify.problems import available, make_problem
from meshverify.run import run_scene

#: a default scene needs a node spacing; 1/6 of the smallest extent keeps every run to seconds
COARSE = 6
#: problems whose parameters have no defaults
NEEDS = {"manufactured": {"u": "sin(pi*x)*sin(pi*y)"}}


def _default_scene(method: str, problem: str) -> dict:
    params = {"name": problem, **NEEDS.get(problem, {})}
    p = make_problem(problem, {k: v for k, v in params.items() if k != "name"})
    cls = available()[problem]
    m = available_methods()[method]
    scene = {"problem": params, "method": {"name": method}, "nodes": {"spacing": p.domain.min_extent / COARSE},
             "outputs": {"vtu": False}}
    if cls.dynamic_only or m.analyses == frozenset({"explicit"}):
        # explicit runs at the problem's own end time, or a short one where it has none
        scene["effects"] = {"dynamics": {} if p.t_end() else {"t_end": 1e-3}}
    return scene


PAIRS = [(m, p) for m in sorted(available_methods()) for p in sorted(available())]


@pytest.mark.parametrize(("method", "problem"), PAIRS, ids=[f"{m}-{p}" for m, p in PAIRS])
def test_every_method_against_every_problem_is_refused_at_load_or_finite(method, problem):
    scene = _default_scene(method, problem)
    try:
        loaded = scene_from_dict(scene)
    except SceneError as exc:
        assert "; allowed: " in str(exc) and str(exc).split(" = ")[0] in str(exc)  # key = value ...; allowed
        return
    try:
        record = run_scene(loaded)
    except SceneError as exc:  # refused by the method before computing anything (input, not a crash)
        assert "; allowed: " in str(exc)
        return
    if record["status"] == "failed":
        assert "traceback" not in record, record["error"]  # a diagnosis, not an unexpected exception
        return
    expected = {q.name for q in loaded.build_problem().quantities() if q.applies(set(loaded.effects))}
    assert set(record["quantities"]) == expected
    for name, q in record["quantities"].items():  # finite, or not measurable with the reason stated
        assert (q["value"] is None and q["not_measured"]) or math.isfinite(q["value"]), (name, q)
    for name, e in record["errors"].items():
        assert math.isfinite(e), (name, e)


def test_rkpm_on_the_1d_bar_is_refused_at_load_naming_the_methods_that_can():
    with pytest.raises(SceneError) as err:
        scene_from_dict({"problem": {"name": "bar_1d"}, "method": {"name": "rkpm"}, "nodes": {"spacing": 0.1}})
    assert str(err.value) == ("method.name = 'rkpm' does not solve 1D problems (problem 'bar_1d' is 1D; the method "
                              "solves 2D); allowed: methods that can: pd")


def test_a_static_run_of_an_explicit_only_problem_is_refused_at_load():
    with pytest.raises(SceneError) as err:
        scene_from_dict({"problem": {"name": "tension_block"}, "method": {"name": "pd"}, "nodes": {"spacing": 0.1}})
    assert str(err.value).startswith("effects.dynamics = (missing) is required: problem 'tension_block' is an "
                                     "explicit-only problem")


def test_a_non_finite_quantity_is_a_failed_run_with_its_diagnosis():
    from meshverify.problems.base import Quantity
    from meshverify.problems.timoshenko_beam import TimoshenkoBeam

    original = TimoshenkoBeam.quantities
    TimoshenkoBeam.quantities = lambda self: [Quantity("broken", 1.0, lambda sol: float("nan"))]
    try:
        record = run_scene(scene_from_dict({"problem": {"name": "timoshenko_beam"}, "method": {"name": "fem"},
                                            "nodes": {"spacing": 6.0}, "outputs": {"vtu": False}}))
    finally:
        TimoshenkoBeam.quantities = original
    assert record["status"] == "failed"
    assert record["error"].startswith("quantities.broken is not finite (nan)")


def test_every_capability_refusal_is_an_input_error():
    assert issubclass(SceneError, MeshverifyError)


def test_a_fracture_energy_that_disagrees_with_the_griffith_reference_is_refused():
    base = {"problem": {"name": "plate_center_crack", "G0": 1e-5}, "method": {"name": "pd"},
            "nodes": {"spacing": 0.05}}
    scene_from_dict({**base, "effects": {"fracture": {"G0": 1e-5}}})  # the same energy: accepted
    with pytest.raises(SceneError) as err:
        scene_from_dict({**base, "effects": {"fracture": {"G0": 2e-5}}})
    assert str(err.value).startswith("effects.fracture.G0 = 2e-05 disagrees with the problem's fracture energy; "
                                     "allowed: 1e-05 (problem.G0")
    with pytest.raises(SceneError) as err:
        scene_from_dict({**base, "effects": {"fracture": {"s0": 1e-3}}})
    assert str(err.value).startswith("effects.fracture.s0 = 0.001 cannot be compared with the Griffith stress")


def test_the_timoshenko_tip_quantity_is_signed():
    from meshverify.problems import make_problem

    q = make_problem("timoshenko_beam").quantities()[0]
    assert q.reference == pytest.approx(0.00890, rel=1e-3)  # +y for the default load P = 1000

    class Wrong:  # a beam that bends the other way by the right amount
        def evaluate(self, x):
            return np.array([[0.0, -q.reference]])

    assert q.measure(Wrong())["rel_error"] == pytest.approx(2.0)
