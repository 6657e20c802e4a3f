"""Spurious low-energy modes of a free square under DNI, SCNI and MSCNI, with a picture (full run 22 s, --quick 2.6 s).

A free body (no supports, no load) has exactly three zero-energy modes in 2D elasticity: two
translations and a rotation. Nodal integration evaluates the strain at one point per node, so it
can miss oscillating displacement fields: either they cost no energy at all (extra zero
eigenvalues, ``n_spurious``) or far less than they should. ``mv.modes`` measures both: the zero
eigenvalues of K, and the stability ratio r = (v.K v) / (v.K_ref v) of the lowest modes against a
reference stiffness with an accurate quadrature; ``energy_ratio_min`` (r_min) near 1 is stable,
r_min falling with h means a soft spurious mode that only looks stable on coarse grids.

On regular grids with support 2, DNI and SCNI have no exact spurious zero (n_spurious = 0), but
their r_min falls like h^2: the odd-even (hourglass) pattern of the lowest mode. MSCNI (SCNI plus
sub-cell stabilisation, Puso et al. 2008) keeps r_min near 0.6 at every h. The picture of each
scheme's lowest non-rigid mode at the finest spacing is saved under ``out`` (default: a folder
in the temp dir), drawn as ``meshverify modes --out`` draws it.

    python examples/spurious_modes_dni_scni.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import meshverify as mv
from meshverify.report.modes import plot_mode

SCHEMES = ("dni", "scni", "mscni")
#: default output folder (outside the repository)
OUT = Path(tempfile.gettempdir()) / "meshverify-examples" / "spurious_modes"



def main(quick: bool = False, out: str | Path = OUT) -> dict:
    spacings = (0.2, 0.1) if quick else (0.1, 0.05, 0.025)
    results: dict[str, dict] = {}
    for scheme in SCHEMES:
        rows = []
        for h in spacings:
            m = mv.modes({"problem": {"name": "free_square"}, "nodes": {"kind": "grid", "spacing": h},
                          "method": {"name": "rkpm", "integration": scheme, "support": 2.0}}, k=10)
            rows.append(m)
            print(f"  {scheme:6s} h = {h:<6g} n_zero = {m['n_zero']} n_rigid = {m['n_rigid']} "
                  f"n_spurious = {m['n_spurious']}  r_min = {m['energy_ratio_min']:.3e}")
        r = [row["energy_ratio_min"] for row in rows]
        slope = math.log(r[0] / r[-1]) / math.log(spacings[0] / spacings[-1])
        picture = plot_mode(rows[-1], Path(out) / f"lowest_mode_{scheme}.png")
        print(f"  {scheme:6s} slope of r_min against h: {slope:.2f}; lowest mode: {picture}")
        results[scheme] = {"n_zero": [row["n_zero"] for row in rows], "n_rigid": [row["n_rigid"] for row in rows],
                           "n_spurious": [row["n_spurious"] for row in rows], "r_min": r, "slope": slope,
                           "picture": str(picture)}
    return {"spacings": list(spacings), **results}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse spacings, a few seconds")
    parser.add_argument("--out", default=OUT, help="folder of the mode pictures")
    args = parser.parse_args()
    main(quick=args.quick, out=args.out)
