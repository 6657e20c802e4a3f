"""Kalthoff-Winkler impact (problem ``kalthoff_winkler``): crack angle from the damage field.

Measured when written (bond-based PMB, plane strain nu = 1/4, m = 3, cfl 0.8, t_end = 90 us, 2 cores):
dx = 1 mm: crack angle 64.1 deg (both cracks alike to 1e-12 deg), 324 steps, about 6 s; dx = 2 mm
(delta = 6 mm): 79.0 deg, diffuse damage, asymmetry 22 deg (too coarse); dx = 0.5 mm: 56.8 deg (the
crack starts at 70 deg, curves to about 50 deg and branches); dx = 0.5 mm with m = 6 (the same
delta = 3 mm as the test): 58.6 deg, the same crack pattern as m = 3; LPS at dx = 1 mm: 61.7 deg.
So the 60-75 deg window holds at the coarse m = 3 lattice, not in the m- or delta-refined runs
(which stay below 60 deg with this fit over the whole, partly branched, path at 90 us).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshverify.errors import SceneError
from meshverify.problems.kalthoff_winkler import crack_path_angle
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict


def kw_scene(spacing: float, effects: dict | None = None) -> dict:
    effects = {"dynamics": {"cfl": 0.8}, "fracture": {"G0": 22170.0}} if effects is None else effects
    return {"problem": {"name": "kalthoff_winkler"}, "nodes": {"spacing": spacing},
            "method": {"name": "pd", "horizon_ratio": 3.0}, "effects": effects,
            "outputs": {"norms": [], "fields": ["u", "damage"], "vtu": False}}


@pytest.fixture(scope="module")
def kalthoff() -> dict:
    record = run_scene(scene_from_dict(kw_scene(0.001)))
    assert record["status"] == "ok", record.get("error")
    return record


@pytest.mark.slow
def test_kalthoff_crack_angle_near_the_experiment(kalthoff):
    q = kalthoff["quantities"]
    assert q["crack_angle"]["reference"] == 70.0
    assert 60.0 <= q["crack_angle"]["value"] <= 75.0  # measured 64.1 deg at dx = 1 mm, m = 3
    assert q["crack_angle_asymmetry"]["value"] < 1.0  # measured 0 (the lattice and the load are symmetric)
    assert kalthoff["effects"] == ["dynamics", "fracture"]
    note = next(n for n in kalthoff["notes"] if n.startswith("explicit"))
    assert ", 324 steps," in note  # 90 us at 0.8 of the stable step 0.348 us


def test_crack_path_angle_of_a_straight_damage_band():
    """A band of damaged lattice particles at 70 degrees from a tip, plus noise damage elsewhere."""
    dx, delta = 1.0, 3.0
    g = np.arange(0.5, 100.0, dx)
    X, Y = np.meshgrid(g, g, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel()])
    tip = (30.0, 20.0)
    t = np.array([math.cos(math.radians(70.0)), math.sin(math.radians(70.0))])
    rel = x - tip
    along, across = rel @ t, rel @ np.array([-t[1], t[0]])
    damage = np.where((along > 0) & (along < 60) & (np.abs(across) < 1.6), 0.5, 0.0)
    damage[(np.abs(x[:, 0] - 90) < 2) & (np.abs(x[:, 1] - 10) < 2)] = 0.9  # unconnected damage: ignored
    angle, n = crack_path_angle(x, damage, tip, 1.0, delta)
    assert angle == pytest.approx(70.0, abs=0.5)
    assert n > 100
    # the mirror image about y = 0 measured from the mirrored tip with side = -1 gives the same angle
    mirror = x * [1.0, -1.0]
    assert crack_path_angle(mirror, damage, (30.0, -20.0), -1.0, delta)[0] == pytest.approx(angle, abs=1e-9)


def test_kalthoff_without_dynamics_is_a_scene_error():
    with pytest.raises(SceneError) as err:
        run_scene(scene_from_dict(kw_scene(0.004, effects={})))
    # refused at load (capabilities): the problem declares explicit runs only
    assert str(err.value).startswith("effects.dynamics = (missing) is required: problem 'kalthoff_winkler' is an "
                                     "explicit-only problem")
    assert str(err.value).endswith("allowed: [effects] dynamics = { cfl = ... } or {}")
