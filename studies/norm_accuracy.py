"""How accurate the shared error-norm rule is (issue 12): each norm at the default rule (8 x 9 Gauss
points on sub-cells of about h per side, ``norms.QUAD_ORDER``) against the same rule on sub-cells of
h/2, for RKPM and FEM runs on the Timoshenko beam, Poisson and the plate with a hole.

    python studies/norm_accuracy.py          # about a minute on 2 cores

Prints one line per run: the norm values and |default - doubled| / doubled. tests/test_norm_accuracy.py
asserts the RKPM, FEM Q2 and FEM P2 rows.
"""

from __future__ import annotations

from meshverify.loader import scene_from_dict
from meshverify.norms import QUAD_ORDER, error_norms
from meshverify.problems import make_problem
from meshverify.run import run_scene_with_solution

CASES = [
    ("timoshenko_beam", 1.0, {"name": "rkpm", "integration": "scni"}),
    ("timoshenko_beam", 1.0, {"name": "rkpm", "integration": "mscni"}),
    ("timoshenko_beam", 0.5, {"name": "rkpm", "integration": "gauss", "order": 4}),
    ("timoshenko_beam", 1.0, {"name": "fem", "element": "P2"}),
    ("timoshenko_beam", 1.0, {"name": "fem", "element": "P1"}),
    ("timoshenko_beam", 1.0, {"name": "fem", "element": "Q2"}),
    ("poisson_sine", 0.1, {"name": "rkpm", "integration": "dni"}),
    ("poisson_sine", 0.1, {"name": "fem", "element": "P1"}),
    ("plate_with_hole", 0.25, {"name": "rkpm", "integration": "scni"}),
    ("plate_with_hole", 0.25, {"name": "fem", "element": "P2"}),
]


def main() -> None:
    print(f"{'problem':16s} {'method':28s} {'h':>5s}  norm: value (|default - doubled| / doubled)")
    for problem, h, method in CASES:
        scene = scene_from_dict({"problem": {"name": problem}, "nodes": {"kind": "grid", "spacing": h},
                                 "method": method, "outputs": {"norms": [], "vtu": False}})
        record, solution = run_scene_with_solution(scene)
        if record["status"] != "ok":
            print(f"{problem:16s} {str(method):28s} failed: {record['error']}")
            continue
        p = make_problem(problem)
        a = error_norms(p, solution, h, ("l2", "h1", "energy"))
        b = error_norms(p, solution, h, ("l2", "h1", "energy"), quadrature=p.domain.quadrature(h / 2, QUAD_ORDER))
        label = "-".join(str(v) for k, v in method.items() if k != "name")
        print(f"{problem:16s} {method['name'] + ' ' + label:28s} {h:5.2f}  "
              + "  ".join(f"{k} {a[k]:.3e} ({abs(a[k] - b[k]) / b[k]:.1e})" for k in a))


if __name__ == "__main__":
    main()
