"""Peridynamic centre crack: failure stress against Griffith's (full run 20 s, --quick 2.7 s).

A 1 x 2 plate with a centre crack 2a = 0.4 under remote tension (scenes/pd/plate_center_crack.toml).
Bond-based peridynamics (PMB, horizon 3 dx) with the ``fracture`` effect: the critical stretch
follows from the fracture energy G0, and a sequentially linear solve breaks the most stretched
bond, rescales the load and repeats until each crack tip has grown by half of a. The quantities of
the result record carry the value and the reference: ``failure_stress`` against Griffith's
sigma_c = sqrt(E G0 / (pi a)) / F with the finite-width factor F, and ``first_break_stress``. The
finest run's folder (result.json and damage.png) is written under ``out``.

    python examples/pd_crack_against_griffith.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import meshverify as mv

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "pd" / "plate_center_crack.toml"
#: default output folder (outside the repository)
OUT = Path(tempfile.gettempdir()) / "meshverify-examples" / "pd_crack"



def main(quick: bool = False, out: str | Path = OUT) -> dict:
    spacings = (0.05, 0.04) if quick else (0.04, 0.025, 0.02)
    base = mv.load_scene(SCENE)  # the shipped scene; only the spacing changes below
    results: dict[str, dict[str, float]] = {}
    print("PD centre crack: stress at failure against Griffith")
    for i, h in enumerate(spacings):
        scene = {"problem": dict(base.problem.params, name=base.problem.name),
                 "nodes": {"kind": "grid", "spacing": h}, "method": {"name": "pd", **base.method.options},
                 "effects": {k: dict(v) for k, v in base.effects.items()},
                 "outputs": {"norms": [], "fields": ["u", "damage"], "vtu": False}}
        last = i == len(spacings) - 1
        result = mv.run(scene, out=Path(out) / f"dx_{h:g}" if last else None)
        if not result.ok:
            raise RuntimeError(f"dx = {h} failed: {result.error}")
        q = result.quantities
        results[f"{h:g}"] = {"failure_stress": q["failure_stress"]["value"],
                             "first_break_stress": q["first_break_stress"]["value"],
                             "griffith": q["failure_stress"]["reference"],
                             "ratio": q["failure_stress"]["value"] / q["failure_stress"]["reference"]}
        r = results[f"{h:g}"]
        print(f"  dx = {h:<6g} failure {r['failure_stress']:.4e}  first break {r['first_break_stress']:.4e}  "
              f"Griffith {r['griffith']:.4e}  failure / Griffith = {r['ratio']:.3f}")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse spacings, a few seconds")
    parser.add_argument("--out", default=OUT, help="folder of the finest run")
    args = parser.parse_args()
    main(quick=args.quick, out=args.out)
