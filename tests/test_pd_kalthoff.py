"""Kalthoff-Winkler impact (problem ``kalthoff_winkler``): crack angle from the damage field.

``crack_angle`` is threshold-free (``crack_direction_angle``): the direction of the straight crack from
each notch tip whose peridynamic damage profile best matches the damage field over 2 to 5 horizons
from the tip. ``crack_angle_path_fit`` is the earlier measure (damage > 0.35, fit beyond 3 horizons),
kept for comparison.

Measured when written (bond-based PMB, plane strain nu = 1/4, cfl 0.8, t_end = 90 us, 2 cores shared,
load 2-9; ``studies/kalthoff_angle.toml``), mean of the two notches, degrees:

    dx mm   m   delta mm   crack_angle   crack_angle_path_fit
    1.333   3   4.00       50.3          60.6
    1.333   4   5.33       52.8          72.7
    1.0     3   3.00       59.1          64.1
    1.0     4   4.00       59.9          66.6
    0.75    3   2.25       49.2          58.2
    0.75    4   3.00       58.9          60.0
    0.5     3   1.50       59.1          56.7
    0.5     4   2.00       61.4          53.9
    mean                   56.3          61.6
    min-max (spread)       49.2-61.4 (12.2)   53.9-72.7 (18.8)
    coarser, not in the statistics:
    1.6     3   4.80       45.3          63.0   (the study's --quick variant)
    1.6     4   6.40       36.7          94.5
    2.0     3   6.00       41.4          79.0   (a particle row on each notch line)
    2.0     4   8.00       58.4          102.2

The threshold-free angle lies in 49-62 degrees at every resolution from 1.333 to 0.5 mm and both
horizon ratios, 8.6 degrees or more below the experiment's 70; refinement does not bring it to 70
(m = 4: 52.8, 59.9, 58.9, 61.4 from 1.333 to 0.5 mm; m = 3 and 4 differ by 2.3 at 0.5 mm). Annuli of
2-4, 2-6 or 3-6 horizons instead of 2-5 move each value by 2.8 degrees at most. The low values
(1.333 mm; 0.75 mm at m = 3) are runs in which the upward crack starts about one horizon ahead of
the tip, so the direction seen from the tip is flatter. At 1.6 and 2 mm (delta 4.8-8 mm) the
annulus reaches 24-40 mm from the tip, into the region where the cracks branch, and the angle drops
to 37-58 degrees; it stays below 65 there too. The old path fit moves with its knobs and with the
part of the path it fits (curved and branched by 90 us): 53.9-72.7 over the eight runs, so its 60-75
degree window held at some resolutions only. At dx = 2 mm a particle row lies on each notch line
(y = +-25 mm) and the two cracks differ by 4-22 degrees. dx = 0.75 mm does not divide the plate
height (200 / 0.75 is not an integer), its lattice is not mirror-symmetric, and its two cracks differ
by 1.0-1.7 degrees; at 1.333, 1 and 0.5 mm they agree to 1e-7 degrees.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshverify.errors import SceneError
from meshverify.problems.kalthoff_winkler import crack_direction_angle, crack_path_angle, straight_crack_damage
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict


def kw_scene(spacing: float, effects: dict | None = None, problem: dict | None = None) -> dict:
    effects = {"dynamics": {"cfl": 0.8}, "fracture": {"G0": 22170.0}} if effects is None else effects
    return {"problem": {"name": "kalthoff_winkler", **(problem or {})}, "nodes": {"spacing": spacing},
            "method": {"name": "pd", "horizon_ratio": 3.0}, "effects": effects,
            "outputs": {"norms": [], "fields": ["u", "damage"], "vtu": False}}


@pytest.fixture(scope="module")
def kalthoff() -> dict:
    record = run_scene(scene_from_dict(kw_scene(0.001)))
    assert record["status"] == "ok", record.get("error")
    return record


@pytest.mark.slow
def test_kalthoff_crack_angle_regression_guard(kalthoff):
    """Regression guard at dx = 1 mm, m = 3 (10-35 s on the shared machine): the window asserted is the one
    that holds at all eight runs of the table above (49.2-61.4 deg, dx 0.5-1.333 mm, m 3 and 4; the
    upper bound at the coarser 1.6 and 2 mm runs too), not a window chosen at this resolution; the
    exact figure below is this run's own, a regression check of the code, not of the physics."""
    q = kalthoff["quantities"]
    assert q["crack_angle"]["reference"] == 70.0
    assert 45.0 <= q["crack_angle"]["value"] <= 65.0  # measured 59.1 here; 49.2-61.4 over dx 0.5-1.333 mm, m 3 and 4
    assert q["crack_angle"]["value"] < q["crack_angle"]["reference"] - 5.0  # below the experiment at every run
    assert q["crack_angle"]["value"] == pytest.approx(59.08, abs=0.05)  # the figure measured at this resolution
    assert q["crack_angle_asymmetry"]["value"] < 1e-6  # mirror-symmetric lattice: 0 at 1.333, 1 and 0.5 mm
    assert q["crack_angle_path_fit"]["value"] == pytest.approx(64.13, abs=0.05)  # old measure, for comparison
    assert kalthoff["effects"] == ["dynamics", "fracture"]
    note = next(n for n in kalthoff["notes"] if n.startswith("explicit"))
    assert ", 324 steps," in note  # 90 us at 0.8 of the stable step 0.348 us


# synthetic damage fields on a unit lattice (dx = 1), tip at (30, 20): particles at half-integers
def lattice(dx: float = 1.0, n: float = 100.0) -> np.ndarray:
    g = np.arange(0.5 * dx, n, dx)
    X, Y = np.meshgrid(g, g, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


TIP = (30.0, 20.0)


def band(x: np.ndarray, angle: float, profile) -> np.ndarray:
    """Damage profile(d) of a straight crack from TIP at ``angle`` degrees (d: signed distance from it)."""
    t = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    rel = x - TIP
    return np.where(rel @ t > 0, profile(rel @ np.array([-t[1], t[0]])), 0.0)


def test_straight_crack_damage_profile():
    """The share of a horizon disc beyond a line at distance s delta: 1/2 on the line, 0 at one horizon,
    even in s, and its integral over s in (-1, 1) is (2 / pi) (int_0^1 acos s ds - int_0^1 s sqrt(1 - s^2) ds)
    = (2 / pi) (1 - 1/3) = 4 / (3 pi)."""
    assert straight_crack_damage(0.0) == pytest.approx(0.5, abs=1e-15)
    assert straight_crack_damage(1.0) == pytest.approx(0.0, abs=1e-15)
    assert straight_crack_damage(1.7) == 0.0 and straight_crack_damage(-0.3) == straight_crack_damage(0.3)
    s = np.linspace(-1.0, 1.0, 200001)
    assert np.trapezoid(straight_crack_damage(s), s) == pytest.approx(4.0 / (3.0 * math.pi), rel=1e-6)


def test_crack_direction_angle_is_exact_on_a_lattice_symmetry_line():
    """At 45 degrees the lattice, the tip and the band are mirror-symmetric about the ray, so S(theta) is
    even about 45 and its maximum, on the 0.25 degree grid, is exactly there (noise that keeps the
    symmetry keeps it too)."""
    x = lattice()
    damage = band(x, 45.0, lambda d: straight_crack_damage(d / 3.0))
    angle, total = crack_direction_angle(x, damage, TIP, 1.0, 3.0)
    assert angle == pytest.approx(45.0, abs=1e-9)
    assert total > 10.0


@pytest.mark.parametrize("m, tol", [(3.0, 1.0), (6.0, 0.4)])
def test_crack_direction_angle_of_noisy_straight_bands(m, tol):
    """Bands off the lattice's symmetry lines with uniform noise damage in [0, 0.05] everywhere (no
    threshold removes it). The continuum matched filter is exact for a band symmetric about its ray
    (the correlation of two even, one-peaked profiles peaks at zero offset); what is left is the
    lattice sum's quadrature error, which falls like (dx / delta)^2: measured max 0.74 deg at m = 3 and
    0.28 deg at m = 6 over 50-85 deg and 10 seeds, hence the tolerances 1.0 and 0.4 deg."""
    x = lattice()
    for angle in (52.0, 63.7, 70.0, 77.3, 84.0):
        for seed in range(3):
            rng = np.random.default_rng(seed)
            clean = band(x, angle, lambda d: straight_crack_damage(d / m))
            damage = np.clip(clean + rng.uniform(0, 0.05, len(x)), 0, 1)
            assert crack_direction_angle(x, damage, TIP, 1.0, m)[0] == pytest.approx(angle, abs=tol)


def test_crack_direction_angle_of_a_diffuse_band_below_the_old_threshold():
    """A diffuse band (Gaussian across, standard deviation delta / 2, peak damage 0.3, below the old 0.35
    threshold, so that fit sees nothing) plus a damaged disc around the tip inside 2 delta (ignored by
    construction): the angle is recovered within the same 1 degree at m = 3 (measured 0.73 deg at worst
    over 50-85 deg)."""
    x, delta = lattice(), 3.0
    rel = x - TIP
    for angle in (58.0, 70.0, 81.0):
        damage = band(x, angle, lambda d: 0.3 * np.exp(-0.5 * (d / (0.5 * delta)) ** 2))
        assert math.isnan(crack_path_angle(x, damage, TIP, 1.0, delta)[0])  # thresholded: no particle qualifies
        damage[np.hypot(rel[:, 0], rel[:, 1]) < 1.9 * delta] = 0.8  # the tip's damage disc
        assert crack_direction_angle(x, damage, TIP, 1.0, delta)[0] == pytest.approx(angle, abs=1.0)
        clean = band(x, angle, lambda d: 0.3 * np.exp(-0.5 * (d / (0.5 * delta)) ** 2))
        measured = crack_direction_angle(x, damage, TIP, 1.0, delta)[0]
        assert measured == crack_direction_angle(x, clean, TIP, 1.0, delta)[0]  # the disc inside 2 delta adds nothing


def test_crack_direction_angle_mirror_and_empty():
    """The lower notch (side -1) in the mirror image gives the same angle; no damage in the annulus: nan."""
    x = lattice()
    damage = band(x, 66.0, lambda d: straight_crack_damage(d / 3.0))
    up = crack_direction_angle(x, damage, TIP, 1.0, 3.0)[0]
    low = crack_direction_angle(x * [1.0, -1.0], damage, (TIP[0], -TIP[1]), -1.0, 3.0)[0]
    assert low == pytest.approx(up, abs=1e-9)
    angle, total = crack_direction_angle(x, np.zeros(len(x)), TIP, 1.0, 3.0)
    assert math.isnan(angle) and total == 0.0


def test_crack_path_angle_of_a_straight_damage_band():
    """The comparison measure: a band of damaged lattice particles at 70 degrees from a tip, plus noise
    damage elsewhere."""
    dx, delta = 1.0, 3.0
    x = lattice(dx)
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


def test_kalthoff_annulus_must_be_an_annulus():
    with pytest.raises(SceneError) as err:
        scene_from_dict(kw_scene(0.004, problem={"angle_inner": 3.0, "angle_outer": 2.0}))
    assert str(err.value).startswith("problem.angle_outer = 2.0 leaves no annulus")


def test_kalthoff_without_dynamics_is_a_scene_error():
    with pytest.raises(SceneError) as err:
        run_scene(scene_from_dict(kw_scene(0.004, effects={})))
    # refused at load (capabilities): the problem declares explicit runs only
    assert str(err.value).startswith("effects.dynamics = (missing) is required: problem 'kalthoff_winkler' is an "
                                     "explicit-only problem")
    assert str(err.value).endswith("allowed: [effects] dynamics = { cfl = ... } or {}")
