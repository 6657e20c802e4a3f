"""Every shipped scene validates; the quick ones run and meet their own problem's reference; the
shipped scenes and studies together exercise every registered integration scheme."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from meshverify.loader import load_scene
from meshverify.run import run_scene

ROOT = Path(__file__).parent.parent
SCENES = sorted((ROOT / "scenes").rglob("*.toml"))
STUDIES = sorted((ROOT / "studies").glob("*.toml"))


def test_there_is_one_scene_per_galerkin_problem_and_method_family():
    from meshverify.problems import available

    for problem, cls in available().items():
        if not cls.galerkin:  # dynamic, 1D and 3D problems of the particle methods
            continue
        for family in ("fem", "rkpm"):
            assert (ROOT / "scenes" / family / f"{problem}.toml").is_file(), (family, problem)


def _integrations(table) -> set[str]:
    """Every `integration = ...` value in a parsed TOML table, at any depth."""
    found = set()
    if isinstance(table, dict):
        if table.get("name") == "rkpm":
            found.add(table.get("integration", "scni"))
        for v in table.values():
            found |= _integrations(v)
    elif isinstance(table, list):
        for v in table:
            found |= _integrations(v)
    return found


def test_every_registered_integration_scheme_is_exercised_by_a_shipped_scene_or_study():
    from meshverify.integration import schemes

    used = set()
    for path in SCENES + STUDIES:
        used |= _integrations(tomllib.loads(path.read_text()))
    assert set(schemes()) <= used, sorted(set(schemes()) - used)


@pytest.mark.parametrize("path", SCENES, ids=[str(p.relative_to(ROOT / "scenes")) for p in SCENES])
def test_scene_validates_and_says_what_it_shows(path):
    scene = load_scene(path)
    assert scene.method.name in ("fem", "rkpm", "sph", "pd")
    assert path.read_text().startswith("#")  # the first line says what the scene shows


@pytest.mark.parametrize("name", ["fem/timoshenko_beam", "fem/cooks_membrane", "fem/plate_with_hole",
                                  "fem/patch_linear", "rkpm/patch_linear", "rkpm/timoshenko_beam"])
@pytest.mark.slow
def test_quick_scene_meets_its_reference(name):
    record = run_scene(load_scene(ROOT / "scenes" / f"{name}.toml"))
    assert record["status"] == "ok"
    limits = {"tip_deflection": 0.01, "uy_mid_right": 0.005, "hoop_stress_max": 0.03}
    for q, v in record["quantities"].items():
        assert v["rel_error"] < limits[q], (q, v)
    if "patch" in name:
        assert record["errors"]["l2"] < 1e-10
