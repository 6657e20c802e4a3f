"""The problem library: exact fields are consistent (gradient, equilibrium, boundary data) and the
known answers hold (Timoshenko tip deflection, Kirsch concentration, manufactured loads); the base
classes and the registry (``meshverify.problem``) load no problem until one is asked for."""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.errors import SceneError
from meshverify.material import Material
from meshverify.problems import Problem, available, get_problem_class, make_problem
from meshverify.problems.plate_with_hole import kirsch_stress
from meshverify.schema import Option, validate_table
from meshverify.solution import Solution

ALL = ["cooks_membrane", "free_square", "manufactured", "patch_linear", "patch_quadratic",
       "plate_with_hole", "poisson_nonsym", "poisson_sine", "timoshenko_beam"]

# (name, params, material) of every problem instance with an exact solution that is checked
EXACT_CASES = {
    "poisson_sine": ("poisson_sine", {}, None),
    "poisson_nonsym": ("poisson_nonsym", {}, None),
    "patch_linear": ("patch_linear", {}, None),
    "patch_quadratic": ("patch_quadratic", {}, None),
    "patch_quadratic-strain": ("patch_quadratic", {}, Material(E=3.0, nu=0.45, plane="strain")),
    "timoshenko": ("timoshenko_beam", {}, None),
    "timoshenko-strain": ("timoshenko_beam", {"L": 10.0, "D": 2.0, "P": -5.0},
                          Material(E=200.0, nu=0.25, plane="strain")),
    "kirsch": ("plate_with_hole", {}, None),
    "kirsch-strain": ("plate_with_hole", {"a": 0.5, "width": 2.0, "sigma0": 3.0},
                      Material(E=7.0, nu=0.35, plane="strain")),
    "manufactured-poisson": ("manufactured", {"u": "exp(x)*sin(2*y) + x**3*y/7", "dirichlet": ["left"]},
                             None),
    "manufactured-elastic": ("manufactured", {"ux": "exp(x)*sin(2*y)", "uy": "x**2*y - y**3/3",
                                              "domain": [0.0, 2.0, 0.0, 1.0],
                                              "dirichlet": ["left", "bottom"]},
                             Material(E=100.0, nu=0.3, plane="strain")),
    "manufactured-polygon": ("manufactured", {"ux": "sin(x + 2*y)", "uy": "cos(3*x) * y",
                                              "polygon": [[0, 0], [2, 0], [2.5, 1.5], [0.5, 1]],
                                              "dirichlet": ["edge0"]},
                             None),
}


def build(case: str) -> Problem:
    name, params, material = EXACT_CASES[case]
    return make_problem(name, params, material)


class ExactSolution(Solution):
    """A 'solution' that is the exact field: quantities must then hit their references."""

    method = "exact"

    def __init__(self, problem: Problem):
        self.problem = problem
        self.n_components = problem.n_components
        self._nodes = problem.domain.structured_points(problem.domain.min_extent / 4)

    @property
    def nodes(self):
        return self._nodes

    @property
    def values(self):
        return self.problem.exact_u(self._nodes)

    def evaluate(self, x):
        return self.problem.exact_u(x)

    def gradient(self, x):
        return self.problem.exact_grad(x)


def interior_points(problem: Problem, n: int = 40, seed: int = 0) -> np.ndarray:
    pts, _ = problem.domain.quadrature(problem.domain.min_extent / 2)
    rng = np.random.default_rng(seed)
    return pts[rng.choice(len(pts), size=min(n, len(pts)), replace=False)]


def fd_gradient(f, x: np.ndarray, h: float) -> np.ndarray:
    """Central differences of f: (n, 2) -> (n, ...) ; returns (n, ..., 2)."""
    cols = []
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


# ---- the registry -----------------------------------------------------------------------------
def test_all_nine_problems_are_registered():
    # the nine static problems, plus the dynamic ones of the particle methods
    assert set(ALL) | {"bar_1d", "oscillating_plate", "tension_block"} <= set(available())


@pytest.mark.parametrize("name", ALL)
def test_problem_declarations(name):
    cls = get_problem_class(name)
    assert cls.description and cls.kind in ("poisson", "elasticity")
    for key, opt in cls.parameters.items():
        assert isinstance(opt, Option) and opt.doc, key
    if cls.resolve_kind({k: o.default for k, o in cls.parameters.items()} | (
            {"ux": "x", "uy": "y"} if name == "manufactured" else {})) == "elasticity":
        assert {"E", "nu", "plane"} <= set(cls.default_material)


@pytest.mark.parametrize("case", sorted(EXACT_CASES))
def test_boundary_conditions_name_existing_parts_once(case):
    problem = build(case)
    parts = [bc.part for bc in problem.boundary_conditions()]
    assert set(parts) <= set(problem.domain.parts)
    assert len(parts) == len(set(parts))
    assert any(bc.kind == "dirichlet" for bc in problem.boundary_conditions())


# ---- exact fields are consistent -----------------------------------------------------------
@pytest.mark.parametrize("case", sorted(EXACT_CASES))
def test_exact_grad_is_the_derivative_of_exact_u(case):
    problem = build(case)
    x = interior_points(problem)
    h = 1e-5 * problem.domain.min_extent
    g = problem.exact_grad(x)
    assert g.shape == (len(x), problem.n_components, 2)
    assert problem.exact_u(x).shape == (len(x), problem.n_components)
    fd = fd_gradient(problem.exact_u, x, h)
    assert np.max(np.abs(fd - g)) <= 1e-6 * np.max(np.abs(g))


@pytest.mark.parametrize("case", sorted(EXACT_CASES))
def test_exact_field_satisfies_the_equation(case):
    """-div sigma(u) = b (elasticity) or -lap u = f (Poisson), by central differences."""
    problem = build(case)
    x = interior_points(problem, seed=1)
    h = 1e-5 * problem.domain.min_extent
    load = problem.body_force(x)
    assert load.shape == (len(x), problem.n_components)
    if problem.kind == "poisson":
        d = fd_gradient(problem.exact_grad, x, h)  # (n, 1, 2, 2)
        residual = -(d[:, 0, 0, 0] + d[:, 0, 1, 1])[:, None] - load
        scale = np.max(np.abs(problem.exact_grad(x))) / problem.domain.min_extent
    else:
        d = fd_gradient(problem.exact_stress, x, h)  # (n, 2, 2, 2): d sigma_ij / d x_k
        residual = -np.einsum("nijj->ni", d) - load
        scale = np.max(np.abs(problem.exact_stress(x))) / problem.domain.min_extent
    assert np.max(np.abs(residual)) <= 1e-6 * (scale + np.max(np.abs(load)))


@pytest.mark.parametrize("case", sorted(EXACT_CASES))
def test_boundary_data_match_the_exact_field(case):
    problem = build(case)
    h = problem.domain.min_extent / 3
    for bc in problem.boundary_conditions():
        pts, normals, _ = problem.domain.boundary_quadrature(bc.part, h)
        if bc.kind == "dirichlet":
            value, exact = bc.value(pts), problem.exact_u(pts)
            comps = list(bc.components) if bc.components is not None else slice(None)
            scale = np.max(np.abs(problem.exact_u(interior_points(problem))))
            assert np.allclose(value[:, comps], exact[:, comps], rtol=0, atol=1e-12 * scale), bc.part
        else:
            value, exact = bc.value(pts, normals), problem.exact_traction(pts, normals)
            assert value.shape == (len(pts), problem.n_components)
            scale = np.max(np.abs(problem.exact_grad(pts) if problem.kind == "poisson"
                                  else problem.exact_stress(pts)))
            assert np.allclose(value, exact, rtol=0, atol=1e-10 * scale), bc.part


@pytest.mark.parametrize("case", sorted(EXACT_CASES))
def test_quantities_of_the_exact_field_hit_their_references(case):
    problem = build(case)
    sol = ExactSolution(problem)
    for q in problem.quantities():
        assert q.source
        assert q.measure(sol)["rel_error"] < 1e-10, q.name


# ---- patch tests ---------------------------------------------------------------------------------
def test_patch_linear_has_distinct_nonzero_coefficients_and_no_load():
    from meshverify.problems.patch import LINEAR, QUADRATIC

    assert np.all(LINEAR != 0) and len(set(LINEAR.ravel())) == LINEAR.size
    assert len(set(np.concatenate([LINEAR.ravel(), QUADRATIC.ravel()]))) == 12
    p = make_problem("patch_linear")
    x = interior_points(p)
    assert np.all(p.body_force(x) == 0)
    assert np.allclose(p.exact_grad(x), LINEAR[None, :, 1:])  # constant gradient
    assert p.expected_rates == {} and make_problem("patch_quadratic").expected_rates == {}


def test_patch_quadratic_body_force_by_hand():
    mat = Material(E=1.0, nu=0.3, plane="stress")
    p = make_problem("patch_quadratic", {}, mat)
    lam, mu = mat.lam, mat.mu
    # u_x = ... + .13 x^2 + .07 xy + .17 y^2, u_y = ... + .09 x^2 + .15 xy + .21 y^2
    bx = -((lam + mu) * (0.26 + 0.15) + mu * (0.26 + 0.34))
    by = -((lam + mu) * (0.07 + 0.42) + mu * (0.18 + 0.42))
    assert np.allclose(p.body_force(np.zeros((3, 2))), [[bx, by]] * 3, rtol=1e-14)


# ---- Timoshenko beam --------------------------------------------------------------------------
def test_timoshenko_tip_deflection_defaults():
    p = make_problem("timoshenko_beam")
    (q,) = p.quantities()
    assert q.name == "tip_deflection"
    assert abs(q.reference - 0.00890) / 0.00890 < 1e-3
    L, D, P, E, nu = 48.0, 12.0, 1000.0, 3e7, 0.3
    closed = P * L * (8 * L**2 + (4 + 5 * nu) * D**2) / (24 * E * D**3 / 12)
    assert q.reference == pytest.approx(closed, rel=1e-13)
    assert p.exact_u(np.array([[L, 0.0]]))[0, 1] > 0  # bends the way the end shear pushes


@pytest.mark.parametrize("case", ["timoshenko", "timoshenko-strain"])
def test_timoshenko_stress_end_shear_and_reactions(case):
    p = build(case)
    L, D, P = p.L, p.D, p.P
    I = D**3 / 12
    x = interior_points(p)
    s = p.exact_stress(x)
    X, Y = x[:, 0], x[:, 1]
    scale = abs(P) * L * D / I
    assert np.allclose(s[:, 0, 0], -P * (L - X) * Y / I, atol=1e-10 * scale)
    assert np.allclose(s[:, 1, 1], 0.0, atol=1e-10 * scale)
    assert np.allclose(s[:, 0, 1], P / (2 * I) * (D**2 / 4 - Y**2), atol=1e-10 * scale)

    bcs = {bc.part: bc for bc in p.boundary_conditions()}
    force, moment = {}, {}
    for part in ("right", "left", "top", "bottom"):
        pts, n, w = p.domain.boundary_quadrature(part, D / 4)
        t = p.exact_traction(pts, n)
        if part in bcs and bcs[part].kind == "neumann":
            assert np.allclose(bcs[part].value(pts, n), t, atol=1e-12 * scale)
        force[part] = w @ t
        moment[part] = w @ (pts[:, 0] * t[:, 1] - pts[:, 1] * t[:, 0])
    assert force["right"] == pytest.approx([0.0, P], abs=1e-9 * abs(P))  # total end shear P
    assert abs(force["right"][1]) == pytest.approx(abs(P), rel=1e-12)
    assert force["left"] == pytest.approx([0.0, -P], abs=1e-9 * abs(P))  # reactions balance
    for free in ("top", "bottom"):
        assert np.allclose(force[free], 0, atol=1e-12 * abs(P))
    assert moment["left"] + moment["right"] == pytest.approx(0.0, abs=1e-9 * abs(P) * L)
    assert moment["right"] == pytest.approx(P * L, rel=1e-12)


def test_timoshenko_plane_strain_uses_converted_constants():
    E, nu = 3e7, 0.3
    ps = make_problem("timoshenko_beam", {}, Material(E=E, nu=nu, plane="strain"))
    Es, nus = E / (1 - nu**2), nu / (1 - nu)
    L, D = 48.0, 12.0
    closed = 1000.0 * L * (8 * L**2 + (4 + 5 * nus) * D**2) / (24 * Es * D**3 / 12)
    assert ps.quantities()[0].reference == pytest.approx(closed, rel=1e-13)


# ---- Kirsch plate with a hole --------------------------------------------------------------
@pytest.mark.parametrize("case", ["kirsch", "kirsch-strain"])
def test_kirsch_stress_concentration_and_far_field(case):
    p = build(case)
    a, s0 = p.a, p.sigma0
    s = p.exact_stress(np.array([[0.0, a], [a, 0.0]]))
    assert s[0, 0, 0] == pytest.approx(3 * s0, rel=1e-12)
    assert s[1, 1, 1] == pytest.approx(-s0, rel=1e-12)
    th = np.linspace(0, np.pi / 2, 7)
    far = p.exact_stress(100 * a * np.column_stack([np.cos(th), np.sin(th)]))
    assert np.allclose(far, np.array([[s0, 0.0], [0.0, 0.0]])[None], rtol=0, atol=0.01 * abs(s0))
    # the displacement field gives Kirsch's stress everywhere (independent formula)
    x = interior_points(p)
    assert np.allclose(p.exact_stress(x), kirsch_stress(x, a, s0), rtol=0, atol=1e-10 * abs(s0))


@pytest.mark.parametrize("case", ["kirsch", "kirsch-strain"])
def test_kirsch_hole_is_traction_free_and_rollers_hold(case):
    p = build(case)
    pts, n, _ = p.domain.boundary_quadrature("hole", p.a / 4)
    assert np.allclose(n, -pts / p.a)  # outward normal of the plate points into the hole
    assert np.max(np.abs(p.exact_traction(pts, n))) < 1e-12 * abs(p.sigma0)
    bcs = {bc.part: bc for bc in p.boundary_conditions()}
    assert bcs["bottom"].components == (1,) and bcs["left"].components == (0,)
    assert bcs["hole"].kind == bcs["right"].kind == bcs["top"].kind == "neumann"
    scale = np.max(np.abs(p.exact_u(interior_points(p))))
    for part, comp in (("bottom", 1), ("left", 0)):
        q, _, _ = p.domain.boundary_quadrature(part, 0.5)
        assert np.max(np.abs(p.exact_u(q)[:, comp])) < 1e-14 * scale


def test_kirsch_hoop_quantity_and_bad_width():
    p = make_problem("plate_with_hole")
    (q,) = p.quantities()
    assert q.name == "hoop_stress_max" and q.reference == 3.0
    assert q.measure(ExactSolution(p))["value"] == pytest.approx(3.0, rel=1e-12)
    with pytest.raises(SceneError) as err:
        make_problem("plate_with_hole", {"a": 2.0, "width": 1.0})
    assert err.value.key == "problem.width"


# ---- Cook's membrane and the free square --------------------------------------------------------
def test_cooks_membrane_geometry_load_and_reference():
    from meshverify.problems.cooks_membrane import REFERENCE_UY

    p = make_problem("cooks_membrane")
    assert not p.has_exact and p.expected_rates == {}
    assert p.material == Material(E=1.0, nu=1 / 3, plane="stress")
    parts = p.domain.parts
    assert (parts["right"].p0, parts["right"].p1) == ((48.0, 44.0), (48.0, 60.0))
    assert (parts["bottom"].p0, parts["bottom"].p1) == ((0.0, 0.0), (48.0, 44.0))
    assert (parts["left"].p0, parts["left"].p1) == ((0.0, 44.0), (0.0, 0.0))
    bcs = {bc.part: bc for bc in p.boundary_conditions()}
    assert bcs["left"].kind == "dirichlet" and bcs["left"].components is None
    pts, n, w = p.domain.boundary_quadrature("right", 2.0)
    assert w @ bcs["right"].value(pts, n) == pytest.approx([0.0, 1.0], abs=1e-14)
    for part in ("top", "bottom"):
        pts, n, _ = p.domain.boundary_quadrature(part, 5.0)
        assert bcs[part].kind == "neumann" and np.all(bcs[part].value(pts, n) == 0)
    (q,) = p.quantities()
    assert q.name == "uy_mid_right" and q.reference == REFERENCE_UY == 23.9677 and q.source
    p2 = make_problem("cooks_membrane", {"F": 2.0})
    assert p2.quantities()[0].reference == pytest.approx(2 * 23.9677)
    from meshverify.errors import MeshverifyError

    with pytest.raises(MeshverifyError, match="problem 'cooks_membrane' has no exact solution"):
        p.exact_u(np.zeros((1, 2)))


def test_free_square_has_no_supports_and_no_load():
    p = make_problem("free_square")
    assert p.free_floating and not p.has_exact and p.expected_rates == {}
    assert p.boundary_conditions() == [] and p.kind == "elasticity"
    assert np.all(p.body_force(np.zeros((4, 2))) == 0)


# ---- manufactured solutions ----------------------------------------------------------------
def test_manufactured_poisson_load():
    p = make_problem("manufactured", {"u": "exp(x)*sin(2*y)"})
    assert p.kind == "poisson" and p.n_components == 1 and p.material is None
    x = interior_points(p)
    X, Y = x[:, 0], x[:, 1]
    assert np.allclose(p.body_force(x)[:, 0], 3 * np.exp(X) * np.sin(2 * Y), rtol=1e-13)
    assert np.allclose(p.exact_grad(x)[:, 0], np.column_stack([np.exp(X) * np.sin(2 * Y),
                                                               2 * np.exp(X) * np.cos(2 * Y)]))
    assert {bc.kind for bc in p.boundary_conditions()} == {"dirichlet"}  # default: all parts


def test_manufactured_elasticity_load_by_hand():
    mat = Material(E=1.0, nu=0.3, plane="stress")
    p = make_problem("manufactured", {"ux": "x**2", "uy": "0"}, mat)
    assert p.kind == "elasticity" and p.n_components == 2
    b = p.body_force(np.array([[0.2, 0.3], [0.7, 0.9]]))
    assert np.allclose(b, [[-2 * (mat.lam + 2 * mat.mu), 0.0]] * 2, rtol=1e-13)
    # no material given: the default one (E = 1, nu = 0.3, plane stress)
    assert make_problem("manufactured", {"ux": "y", "uy": "x"}).material == mat


def test_manufactured_constants_broadcast_and_syntax_variants():
    p = make_problem("manufactured", {"u": "2"})
    x = interior_points(p, n=7)
    assert p.exact_u(x).shape == (7, 1) and np.all(p.exact_u(x) == 2.0)
    assert p.exact_grad(x).shape == (7, 1, 2) and np.all(p.exact_grad(x) == 0)
    assert p.body_force(x).shape == (7, 1) and np.all(p.body_force(x) == 0)
    q = make_problem("manufactured", {"u": "x^2 + pi*E**y + atan2(y, x + 1)"})
    X, Y = x[:, 0], x[:, 1]
    assert np.allclose(q.exact_u(x)[:, 0], X**2 + np.pi * np.e**Y + np.arctan2(Y, X + 1))


def test_manufactured_dirichlet_parts_and_polygon():
    p = make_problem("manufactured", {"u": "x*y", "dirichlet": ["left", "top"]})
    kinds = {bc.part: bc.kind for bc in p.boundary_conditions()}
    assert kinds == {"left": "dirichlet", "top": "dirichlet", "bottom": "neumann", "right": "neumann"}
    tri = make_problem("manufactured", {"u": "x + y", "polygon": [[0, 0], [1, 0], [0, 1]]})
    assert sorted(tri.domain.parts) == ["edge0", "edge1", "edge2"]
    assert tri.domain.area == pytest.approx(0.5)
    free = make_problem("manufactured", {"u": "x*y", "dirichlet": []})
    assert free.free_floating and not p.free_floating


@pytest.mark.parametrize("expr, reason", [
    ("exp(x)*sin(2*y", "valid expression"),
    ("x +", "valid expression"),
    ("z*x", "unknown name(s) z"),
    ("foo(x)", "unknown name(s) foo"),
    ("x.__class__", "unknown name(s) __class__"),
    ("x.exp", "operator '.'"),
    ("__import__('os').system('true')", "unknown name(s) __import__"),
    ("lambda: 1", "unknown name(s) lambda"),
    ("x > 1", "operator '>'"),
    ("x, y", "not a scalar expression"),
    ("1/0", "finite real"),
    ("sqrt(x - 2)", "non-finite value"),
    ("log(x - 0.5)", "non-finite"),
    ("", "is empty"),
])
def test_manufactured_bad_expression_names_the_key(expr, reason):
    with pytest.raises(SceneError) as err:
        make_problem("manufactured", {"u": expr})
    assert err.value.key == "problem.u" and err.value.value == expr
    assert reason in str(err.value)
    assert "allowed: a sympy expression in x and y" in str(err.value)
    with pytest.raises(SceneError) as err:
        make_problem("manufactured", {"ux": "x", "uy": expr or " "})
    assert err.value.key == "problem.uy"


@pytest.mark.parametrize("params, key", [
    ({"u": "x", "ux": "x", "uy": "y"}, "problem.u"),
    ({}, "problem.u"),
    ({"ux": "x"}, "problem.uy"),
    ({"uy": "x"}, "problem.ux"),
    ({"u": "x", "polygon": [[0, 0], [1, 0]]}, "problem.polygon"),
    ({"u": "x", "polygon": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "problem.polygon"),  # bow tie
    ({"u": "x", "polygon": "square"}, "problem.polygon"),
    ({"u": "x", "polygon": [[0, 0], [1, 0], [0, 1]], "domain": [0, 2, 0, 1]}, "problem.polygon"),
    ({"u": "x", "domain": [1.0, 0.0, 0.0, 1.0]}, "problem.domain"),
    ({"u": "x", "domain": [0.0, 1.0, 0.0]}, "problem.domain"),
    ({"u": "x", "dirichlet": ["left", "edge0"]}, "problem.dirichlet"),
])
def test_manufactured_bad_parameter_combinations_name_the_key(params, key):
    cls = get_problem_class("manufactured")
    with pytest.raises(SceneError) as err:
        full = {k: o.default for k, o in cls.parameters.items()} | params
        cls.resolve_kind(full)
        make_problem("manufactured", params)
    assert err.value.key == key


def test_manufactured_kind_is_selected_by_the_scene_keys():
    """As the scene loader does it: validate [problem], resolve the kind, build."""
    cls = get_problem_class("manufactured")
    assert cls.kind == "poisson"  # the class default
    table = {"ux": "exp(x)*sin(2*y)", "uy": "x**2*y - y**3/3", "domain": [0, 2, 0, 1],
             "dirichlet": ["left", "bottom"]}
    params = validate_table(table, cls.parameters, "problem.")
    assert cls.resolve_kind(params) == "elasticity"
    p = make_problem("manufactured", params, Material(E=100.0, nu=0.3, plane="strain"))
    assert p.kind == "elasticity" and p.n_components == 2 and p.domain.bbox == (0.0, 0.0, 2.0, 1.0)
    assert cls.resolve_kind(validate_table({"u": "x*y"}, cls.parameters, "problem.")) == "poisson"
    with pytest.raises(SceneError) as err:
        validate_table({"u": 3}, cls.parameters, "problem.")
    assert err.value.key == "problem.u"


def test_manufactured_scene_loads_with_its_material():
    from meshverify.scene import scene_from_dict

    base = {"name": "m", "nodes": {"kind": "grid", "spacing": 0.25}, "method": {"name": "fem"}}
    scene = scene_from_dict({**base, "problem": {"name": "manufactured", "ux": "x*y", "uy": "sin(x)"},
                             "material": {"E": 5.0}})
    p = scene.build_problem()
    assert p.kind == "elasticity" and p.material.E == 5.0
    scene = scene_from_dict({**base, "problem": {"name": "manufactured", "u": "x*y"}})
    assert scene.build_problem().kind == "poisson"
    with pytest.raises(SceneError) as err:
        scene_from_dict({**base, "problem": {"name": "manufactured", "u": "x*yy"}})
    assert err.value.key == "problem.u"


def test_the_base_classes_and_the_registry_load_no_problem_until_asked():
    """``meshverify.problem`` (what methods, the norms and the run context name) imports no problem
    and no method; its look-ups load the library on first use, the same classes as the library's API."""
    import subprocess
    import sys

    code = ("import sys\nimport meshverify.problem as p\nimport meshverify.indicators, meshverify.norms\n"
            "loaded = sorted(m for m in sys.modules if m.startswith(('meshverify.problems', 'meshverify.rk', "
            "'meshverify.sph', 'meshverify.pd', 'fem_reference')))\n"
            "print(loaded, p.make_problem('poisson_sine').name, 'meshverify.problems.taylor_bar' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["[]", "poisson_sine", "True"]
    from meshverify import problem

    assert problem.available() == available() and problem.get_problem_class("taylor_bar") is get_problem_class(
        "taylor_bar") and problem.Problem is Problem
