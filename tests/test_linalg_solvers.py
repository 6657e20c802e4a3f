"""The solves of RKPM's symmetric positive definite systems (issue 12, item 5): CHOLMOD with a
nested-dissection ordering and AMG-CG agree with SuperLU, the size rule picks the solver its
measurements justify (``linalg.choose_spd_solver``), and an AMG that does not converge says which
key to change and to what."""

from __future__ import annotations

import re

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import meshverify.linalg as linalg
import meshverify.rk.method as rk
from meshverify.errors import SolveError
from meshverify.loader import scene_from_dict
from meshverify.run import run_scene


@pytest.fixture(scope="module")
def scni_system():
    """K, f and the nodes of SCNI on the Timoshenko beam at h = 1 (637 nodes, 1274 unknowns)."""
    grabbed = {}
    real = rk._solve_linear

    def grab(K, f, solver, points=None, info=None):
        grabbed.update(K=K, f=f, points=points)
        return real(K, f, solver, points, info)

    rk._solve_linear = grab
    try:
        rec = run_scene(scene_from_dict({"problem": {"name": "timoshenko_beam"},
                                         "nodes": {"kind": "grid", "spacing": 1.0},
                                         "method": {"name": "rkpm", "integration": "scni"},
                                         "outputs": {"norms": [], "vtu": False}}))
    finally:
        rk._solve_linear = real
    assert rec["status"] == "ok", rec.get("error")
    K, f = grabbed["K"], grabbed["f"]
    return K, f, grabbed["points"], spla.splu(sp.csc_matrix(K)).solve(f)


def _rel(x, y):
    return np.linalg.norm(x - y) / np.linalg.norm(y)


def test_nested_dissection_is_a_permutation(scni_system):
    K, _, points, _ = scni_system
    p = linalg._dof_ordering(K, points)
    assert np.array_equal(np.sort(p), np.arange(K.shape[0]))
    # the components of a node stay together
    n = len(points)
    assert np.array_equal(p[1::2], p[0::2] + n)


def test_cholmod_agrees_with_superlu(scni_system):
    pytest.importorskip("cvxopt")
    K, f, points, ref = scni_system
    info = {}
    x = linalg.spd_solve(K, f, points, "cholmod", info)
    assert info["solver"] == "cholmod"
    assert _rel(x, ref) < 1e-8


def test_amg_agrees_with_superlu(scni_system):
    K, f, points, ref = scni_system
    info = {}
    x = linalg.spd_solve(K, f, points, "amg", info)
    assert info["solver"] == "amg" and info["levels"] >= 2
    assert _rel(x, ref) < 1e-8


def test_direct_is_superlu(scni_system):
    K, f, points, ref = scni_system
    info = {}
    x = linalg.spd_solve(K, f, points, "direct", info)
    assert info["solver"] == "superlu"
    # SuperLU itself, with the ordering superlu_ordering picks (in symmetric mode; against the default COLAMD
    # ordering the two differ by round-off of another pivot order, not of another solver)
    same = spla.splu(sp.csc_matrix(K), permc_spec=linalg.superlu_ordering(sp.csc_matrix(K))).solve(f)
    assert _rel(x, same) < 1e-13 and _rel(x, ref) < 1e-10  # measured 1.8e-14 (symmetric mode) and 1.2e-12


@pytest.mark.parametrize(("n", "cholmod", "pardiso", "expected"), [
    (49_770, True, False, "cholmod"),
    (499_500, True, True, "cholmod"),        # SCNI 2.5e5 nodes: direct, 7.8 GB
    (1_000_000, True, True, "amg"),
    (499_500, False, True, "pardiso"),
    (199_396, False, False, "superlu"),      # SCNI 1e5 nodes without extras: 52.8 s, 7.3 GB
    (499_500, False, False, "amg"),          # SuperLU would need > 18 GB
])
def test_the_size_rule(n, cholmod, pardiso, expected):
    assert linalg.choose_spd_solver("auto", n, cholmod=cholmod, pardiso=pardiso) == expected


def test_an_explicit_choice_is_kept():
    assert linalg.choose_spd_solver("direct", 10**7) == "superlu"
    assert linalg.choose_spd_solver("amg", 10) == "amg"
    with pytest.raises(SolveError, match=r"method\.solver = 'lu' is not one of auto, cholmod, pardiso, direct, amg"):
        linalg.choose_spd_solver("lu", 10)


def test_the_option_offers_the_solvers():
    assert rk._COMMON_OPTIONS["solver"].choices == linalg.SPD_SOLVERS


def test_a_missing_cholmod_is_named(monkeypatch, scni_system):
    K, f, points, _ = scni_system
    monkeypatch.setattr(linalg, "have_cholmod", lambda: False)
    with pytest.raises(SolveError) as err:
        linalg.spd_solve(K, f, points, "cholmod")
    assert str(err.value) == "method.solver = 'cholmod' needs the optional package cvxopt (pip install cvxopt)"
    monkeypatch.setattr(linalg, "have_pardiso", lambda: False)
    info = {}
    linalg.spd_solve(K, f, points, "auto", info)
    assert info["solver"] == "superlu"


def test_auto_falls_back_to_lu_on_an_indefinite_matrix():
    pytest.importorskip("cvxopt")
    A = sp.diags([4.0, -3.0, 2.0, 5.0]).tocsr() + sp.csr_matrix(np.full((4, 4), 0.1))
    b = np.arange(1.0, 5.0)
    info = {}
    x = linalg.spd_solve(A, b, None, "auto", info)
    assert info["solver"] == "superlu" and np.allclose(A @ x, b)
    with pytest.raises(SolveError, match=r"^method\.solver = 'cholmod': K is not positive definite"):
        linalg.spd_solve(A, b, None, "cholmod")


def test_an_amg_that_does_not_converge_says_what_to_try(scni_system):
    K, f, points, _ = scni_system
    with pytest.raises(SolveError) as err:
        linalg.amg_solve(K, f, points, choice="amg", maxiter=3)
    assert re.fullmatch(
        r"method\.solver = 'amg': AMG-CG did not converge: relative residual \d\.\de-\d\d after 3 iterations "
        r"\(needs 1e-11\); try method\.solver = 'cholmod' \(pip install cvxopt\) or 'direct' \(SuperLU\), "
        r"which need more memory, or a coarser node set", str(err.value)), str(err.value)


@pytest.mark.parametrize(("method", "solver"), [
    ({"name": "rkpm", "integration": "scni"}, "cholmod" if linalg.have_cholmod() else "superlu"),
    ({"name": "rkpm", "integration": "mscni", "solver": "direct"}, "superlu"),
    ({"name": "fem", "element": "P1"}, "superlu"),
    ({"name": "fem", "element": "P2", "solver": "skfem"}, "spsolve"),
])
def test_the_record_names_the_linear_solver_that_ran(method, solver):
    """Issue 11 item 7: result.json says which linear solver ran (the bench prints it from there)."""
    rec = run_scene(scene_from_dict({"problem": {"name": "timoshenko_beam"}, "nodes": {"kind": "grid", "spacing": 2.0},
                                     "method": method, "outputs": {"norms": ["energy"], "vtu": False}}))
    assert rec["status"] == "ok" and rec["linear_solver"] == solver


def test_superlu_symmetric_mode_solves_mscni_without_pivoting(scni_system):
    """The SuperLU fallback keeps diagonal pivots for a symmetric K (issue 12: MSCNI's solve went from
    235 s to 5 s at 33 410 dofs) and still solves K to round-off."""
    K, f, _, x_ref = scni_system
    x = linalg._superlu_spd(K, f)
    assert _rel(x, x_ref) < 1e-10 and np.linalg.norm(K @ x - f) < 1e-10 * np.linalg.norm(f)
