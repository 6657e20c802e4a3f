"""The peridynamics plate study (studies/pd_plate_tension.toml) expands as documented: four PD variants and
FEM P2 at four spacings down to dx = 1/200 (issue 11, item 5; the measured errors are in tests/test_pd.py
and the study's report)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from meshverify.studies import load_study

STUDY = Path(__file__).parent.parent / "studies" / "pd_plate_tension.toml"
LABELS = ("pd-bond", "pd-bond-iso", "pd-bond-iso-row", "pd-lps", "fem-P2")


def test_pd_plate_study_has_four_spacings_down_to_1_200_for_every_variant():
    full = load_study(STUDY)
    assert Counter(r.label for r in full.runs) == {label: 4 for label in LABELS}
    assert sorted({r.scene["nodes"]["spacing"] for r in full.runs}) == [0.005, 0.01, 0.02, 0.04]
    assert {r.scene["material"]["nu"] for r in full.runs} == {1.0 / 3.0}  # the nu bond-based PD fixes
    options = {r.label: r.scene["method"] for r in full.runs}
    assert options["pd-bond"].get("stencil_correction", "none") == "none"
    assert options["pd-bond-iso"]["stencil_correction"] == "isotropic"
    assert options["pd-bond-iso-row"]["load_layer"] == "row"
    quick = load_study(STUDY, quick=True)
    assert len(quick.runs) == 2 * len(LABELS)
    assert sorted({r.scene["nodes"]["spacing"] for r in quick.runs}) == [0.02, 0.04]
