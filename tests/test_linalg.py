"""The SuperLU ordering of the shared direct solve is chosen per matrix (issue 15, item 5):
COLAMD for FEM P1 (MMD took 118 s against 0.43 s at 63k dofs) and for RKPM on graded nodes (72.5 s
against 24.3 s at 13.6k dofs), MMD for RKPM on uniform nodes (20.2 s against 63.3 s at 116k dofs).
Here the rule is checked on small models of the same stencils (the rule reads nonzeros per row,
which the stencil fixes, not the size), and the solve it picks is checked against another."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import meshverify.linalg as linalg
from meshverify.loader import scene_from_dict
from meshverify.run import run_scene


@pytest.mark.parametrize(("problem", "method", "spacing", "ordering"), [
    ("poisson_sine", {"name": "fem", "element": "P1"}, 0.05, "COLAMD"),
    ("plate_with_hole", {"name": "rkpm", "integration": "scni"}, 0.25, "COLAMD"),
    ("timoshenko_beam", {"name": "rkpm", "integration": "scni"}, 0.5, "MMD_AT_PLUS_A"),
])
@pytest.mark.slow
def test_the_ordering_follows_the_stencil(monkeypatch, problem, method, spacing, ordering):
    seen = []
    real = spla.splu

    def spy(A, permc_spec=None, **kw):
        seen.append((permc_spec, A.nnz / A.shape[0]))
        lu = real(A, permc_spec=permc_spec, **kw)
        x = lu.solve(np.ones(A.shape[0]))
        assert np.allclose(A @ x, 1.0, rtol=1e-8, atol=1e-8 * np.abs(A).max())  # the factor solves A
        return lu

    monkeypatch.setattr(linalg, "have_pardiso", lambda: False)
    monkeypatch.setattr(linalg, "have_cholmod", lambda: False)  # SuperLU is the fallback this test is about
    monkeypatch.setattr(linalg.spla, "splu", spy)
    rec = run_scene(scene_from_dict({"problem": {"name": problem}, "method": method,
                                     "nodes": {"kind": "grid", "spacing": spacing}, "outputs": {"vtu": False}}))
    assert rec["status"] == "ok", rec.get("error")
    assert seen and seen[-1][0] == ordering, seen
