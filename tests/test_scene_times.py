"""Every shipped scene states its time, and the time is a measurement (issue 28): the "# Time:"
line in its header is within 2x (or half a second) of the CPU seconds that studies/scene_times.py
measured, cold and warm, and read from reports/scene_times/scene_times.json."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TABLE = json.loads((ROOT / "reports" / "scene_times" / "scene_times.json").read_text())
ROWS = {r["scene"]: r for r in TABLE["rows"]}
SCENES = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "scenes").glob("*/*.toml"))
TIME = re.compile(r"^# Time: about ([\d.]+) (s|min) of CPU cold, ([\d.]+) (s|min) warm \(studies/scene_times\.py\)$",
                  re.M)


def _s(value: str, unit: str) -> float:
    return float(value) * (60.0 if unit == "min" else 1.0)


def _close(stated: float, measured: float) -> bool:
    return abs(stated - measured) <= 0.5 or max(stated, measured) <= 2.0 * min(stated, measured)


@pytest.mark.parametrize("scene", SCENES)
def test_a_scene_states_its_measured_time(scene):
    row = ROWS.get(scene)
    assert row is not None, f"{scene} is not in reports/scene_times (run python studies/scene_times.py)"
    assert row.get("status") in ("ok", "failed", "refused") and "cold_cpu_s" in row, row
    if row["status"] == "refused":  # a scene kept to show a refusal says so in its header
        assert "refuse" in (ROOT / scene).read_text().split("\n[", 1)[0], scene
    header = "\n".join(ln for ln in (ROOT / scene).read_text().splitlines()[:12] if ln.startswith("#"))
    m = TIME.search(header)
    assert m, f"{scene}: no '# Time: about N s of CPU cold, M s warm (studies/scene_times.py)' line in its header"
    cold, warm = _s(m.group(1), m.group(2)), _s(m.group(3), m.group(4))
    assert _close(cold, row["cold_cpu_s"]), (scene, cold, row["cold_cpu_s"])
    assert _close(warm, row["warm_cpu_s"]), (scene, warm, row["warm_cpu_s"])


def test_the_time_check_fails_on_a_stated_time_off_by_more_than_2x():
    assert _close(10.0, 19.0) and _close(0.2, 0.6) and not _close(1.0, 2.6) and not _close(38.0, 7.6)
