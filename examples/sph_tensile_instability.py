"""SPH tensile instability: updated-Lagrangian SPH grows in tension, not in compression (full run 2.5 s, --quick 1.5 s).

Swegle et al. (1995): in updated-Lagrangian SPH with a standard kernel, a uniform tensile stress
acts like a negative stiffness on particle pairs, and any small perturbation of the lattice grows
exponentially (particles clump in pairs); under compression the same perturbation stays bounded.
The problem ``tension_block`` is a periodic block under uniform biaxial stress sigma0 = +-0.01 E
with particles perturbed by 1e-3 dx; its quantity ``growth_factor`` is the rms deviation from the
lattice at the end time over its initial value, and ``mode_longitudinal`` the share of the
dominant mode that is longitudinal (1 = pairing). The total-Lagrangian formulation (kernel on
the reference configuration) removes the instability; Monaghan's artificial stress (the effect
``artificial_stress``, epsilon = 0.3, n = 4) removes the pairing mode and cuts the growth by an
order of magnitude, but a transverse mode still grows by t = 2 (as in reports/sph_tensile_instability/). This is
studies/sph_tensile_instability.toml as a script (40 x 40 particles, t in [0, 2]); --quick uses
20 x 20 particles.

    python examples/sph_tensile_instability.py [--quick]
"""

from __future__ import annotations

import argparse

import meshverify as mv

DYNAMICS = {"dynamics": {"cfl": 0.5}}
CASES = {
    "UL tension": (0.01, "updated_lagrangian", DYNAMICS),
    "UL compression": (-0.01, "updated_lagrangian", DYNAMICS),
    "UL + artificial stress": (0.01, "updated_lagrangian",
                               {**DYNAMICS, "artificial_stress": {"epsilon": 0.3, "n": 4}}),
    "TL tension": (0.01, "total_lagrangian", DYNAMICS),
}


def main(quick: bool = False) -> dict:
    spacing = 0.05 if quick else 0.025
    results: dict[str, dict[str, float]] = {}
    print(f"tension block, dx = {spacing:g}, t in [0, 2]: growth factor of the lattice perturbation")
    for label, (stress, formulation, effects) in CASES.items():
        result = mv.run({"problem": {"name": "tension_block", "stress": stress},
                         "nodes": {"kind": "grid", "spacing": spacing},
                         "method": {"name": "sph", "formulation": formulation, "h_ratio": 1.3},
                         "effects": effects, "outputs": {"norms": [], "vtu": False}})
        if not result.ok:
            raise RuntimeError(f"{label} failed: {result.error}")
        q = {name: v["value"] for name, v in result.quantities.items()}
        results[label] = q
        print(f"  {label:24s} growth factor = {q['growth_factor']:9.3g}  growth rate = {q['growth_rate']:6.3f}"
              f"  longitudinal share = {q['mode_longitudinal']:.2f}")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 x 20 particles, a few seconds")
    main(quick=parser.parse_args().quick)
