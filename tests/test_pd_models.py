"""PD model objects (``meshverify.pd.models``) and their compiled bond loops written once for 2 and 3
components (``meshverify.pd.compiled``).

The unified kernels are checked against a plain numpy transcription of the formulas on a random
(non-lattice) bond family in 2D and 3D (about 850 bonds), for each model, with and without breaking:
measured differences 3e-16 to 1.1e-15 of the largest force and up to 1.7e-15 of the largest energy
density (the kernel's cancellation-free extension against |xi + eta| - |xi| at strains of a few per
cent, and the summation order), and exactly the same broken bonds (30-36 % of them).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshverify.errors import SceneError, SolveError
from meshverify.material import Material
from meshverify.methods import get_method
from meshverify.pd import lps as lps_module
from meshverify.pd import models, solvers
from meshverify.pd import pmb as pmb_module
from meshverify.pd.bench import lattice_bonds
from meshverify.pd.bonds import BondFamily
from meshverify.pd.lps import LPS
from meshverify.pd.method import OPTIONS
from meshverify.pd.pmb import BondBased
from meshverify.problems import make_problem
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict

DEFAULTS = {k: o.default for k, o in OPTIONS.items()}


def random_family(dim: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, BondFamily]:
    """Random points in the unit box (n, dim), all pairs closer than delta = 0.35 as directed CSR bonds
    (both directions, sorted by neighbour), random positive partial volumes, and a random u (n, dim)
    of a few per cent of the bond lengths."""
    rng = np.random.default_rng(seed)
    n = 60 if dim == 2 else 90
    x = rng.random((n, dim))
    pairs = np.array(sorted(cKDTree(x).query_pairs(0.35)))
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(i, minlength=n))])
    length = np.linalg.norm(x[j] - x[i], axis=1)
    bonds = BondFamily(indptr, j.astype(np.int64), length, 0.01 + 0.02 * rng.random(len(i)), 0.35)
    u = 0.01 * rng.standard_normal((n, dim))
    return x, u, bonds


def breaking_flags(x: np.ndarray, u: np.ndarray, bonds: BondFamily, seed: int = 1) -> SimpleNamespace:
    """s0 at the median positive stretch, 10 % of the bonds broken already, 10 % of particles unbreakable."""
    rng = np.random.default_rng(seed)
    i, j = bonds.owner, bonds.indices
    s = (np.linalg.norm(x[j] + u[j] - x[i] - u[i], axis=1) - bonds.length) / bonds.length
    intact = (rng.random(bonds.n_bonds) > 0.1).astype(np.uint8)
    breakable = (rng.random(len(x)) > 0.1).astype(np.uint8)
    return SimpleNamespace(s0=float(np.median(s[s > 0])), intact=intact, breakable=breakable)


def reference(model: str, x, u, bonds, params, flags) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Numpy transcription of the module docstrings' formulas: f (n, dim), w (n,), intact after (nb,)."""
    n, dim = x.shape
    i, j = bonds.owner, bonds.indices
    xi, eta = x[j] - x[i], u[j] - u[i]
    L = np.linalg.norm(xi, axis=1)
    r = np.linalg.norm(xi + eta, axis=1)
    e = r - L
    M = (xi + eta) / r[:, None]
    keep = np.ones(bonds.n_bonds, bool)
    if flags is not None:
        keep = flags.intact.astype(bool)
        keep &= ~((e > flags.s0 * L) & flags.breakable[i].astype(bool) & flags.breakable[j].astype(bool))
    k = keep.astype(float)

    def per_particle(v):
        return np.bincount(i, v, minlength=n)

    if model == "bond":
        s = e / L
        tf = k * params["coef"] * s
        w = 0.25 * per_particle(k * params["coef"] * s * s * L)
    else:
        wv = params["wvol"] * k
        theta = dim * params["inv_m"] * per_particle(L * e * wv)
        edi, edj = e - theta[i] * L / dim, e - theta[j] * L / dim
        A, B = params["A"], params["B"]
        tf = (A[i] * theta[i] * L + B[i] * edi + A[j] * theta[j] * L + B[j] * edj) * wv
        w = 0.5 * B * per_particle(wv * edi**2) + 0.5 * params["bulk"] * theta**2
    f = np.column_stack([per_particle(tf * M[:, c]) for c in range(dim)])
    return f, w, keep


def random_params(model: str, bonds: BondFamily, seed: int = 2) -> dict:
    rng = np.random.default_rng(seed)
    n = bonds.n_particles
    if model == "bond":
        return {"model": "bond", "coef": bonds.volume * (1.0 + rng.random(bonds.n_bonds)), "c": 1.0}
    inv_m = 1.0 / np.bincount(bonds.owner, bonds.length**2 * bonds.volume, minlength=n)
    return {"model": "lps", "wvol": bonds.volume.copy(), "inv_m": inv_m, "bulk": 1.0 + rng.random(n),
            "A": (2.0 + rng.random(n)) * inv_m, "B": (3.0 + rng.random(n)) * inv_m}


@pytest.mark.parametrize("breaking", [False, True], ids=["plain", "breaking"])
@pytest.mark.parametrize("model", ["bond", "lps"])
@pytest.mark.parametrize("dim", [2, 3])
def test_unified_kernels_match_a_numpy_reference(dim, model, breaking):
    x, u, bonds = random_family(dim)
    params = random_params(model, bonds)
    flags = breaking_flags(x, u, bonds) if breaking else None
    f_ref, w_ref, keep = reference(model, x, u, bonds, params, flags)
    obj = models.get_model(model)(params)
    state = obj.new_state(bonds, dim, flags)
    f, w = obj.forces(x, u, state)
    assert f.shape == (len(x), dim)
    assert np.max(np.abs(f - f_ref)) < 1e-12 * np.max(np.abs(f_ref))  # measured <= 1.1e-15
    assert np.max(np.abs(w - w_ref)) < 1e-12 * np.max(np.abs(w_ref))  # measured <= 1.7e-15
    if breaking:
        assert np.array_equal(flags.intact.astype(bool), keep)
        assert 1.0 - keep.mean() > 0.2  # the stretch test ran (10 % were broken before; measured 0.30-0.36)
    if model == "lps":
        theta = obj.fields(state)["dilatation"]
        assert theta.shape == (len(x),) and np.any(theta != 0.0)


@pytest.mark.parametrize("breaking", [False, True], ids=["plain", "breaking"])
def test_a_flat_3d_family_has_the_2d_pmb_forces(breaking):
    """The 2D lattice with z = 0 and u_z = 0 run through the 3D PMB variant: the 2D forces, f_z = 0.
    (Not so for LPS: its 3D dilatation is (3 / m) sum |xi| e w, a different model of a flat family.)"""
    x, u, bonds, _ = lattice_bonds(3e3)
    u = 30.0 * u  # strains of a few per cent, so that bonds break
    obj = BondBased(random_params("bond", bonds))
    out = {}
    for dim in (2, 3):
        pad = np.zeros((len(x), dim - 2))
        x_d, u_d = np.ascontiguousarray(np.hstack([x, pad])), np.ascontiguousarray(np.hstack([u, pad]))
        flags = breaking_flags(x, u, bonds) if breaking else None
        f, w = obj.forces(x_d, u_d, obj.new_state(bonds, dim, flags))
        out[dim] = (f.copy(), w.copy(), None if flags is None else flags.intact)
    (f2, w2, i2), (f3, w3, i3) = out[2], out[3]
    assert np.max(np.abs(f3[:, :2] - f2)) <= 1e-15 * np.max(np.abs(f2)) and not f3[:, 2].any()
    assert np.max(np.abs(w3 - w2)) <= 1e-15 * np.max(np.abs(w2))
    if breaking:
        assert np.array_equal(i2, i3) and (i2 == 0).sum() > 0.2 * bonds.n_bonds  # measured 29 %


def test_the_registry_is_what_the_method_option_offers():
    assert list(models.available_models()) == ["bond", "lps"]
    assert OPTIONS["model"].choices == ("bond", "lps")
    assert models.get_model("bond") is BondBased and models.get_model("lps") is LPS
    with pytest.raises(SceneError) as err:
        models.get_model("correspondence")
    assert str(err.value).startswith("method.model = 'correspondence' is an unknown peridynamic model")


def test_a_new_model_is_one_class_and_one_registration(monkeypatch):
    """A throw-away model registered in one line is built and run by the solvers with no other edit."""

    class Stiffer(BondBased):
        name = "stiffer"
        label = "twice-stiff bond-based"

        @classmethod
        def build(cls, material, lattice):
            base = BondBased.build(material, lattice)
            return cls({**base.params, "model": cls.name, "coef": 2.0 * base.params["coef"]}, "stiffer")

    monkeypatch.setattr(models, "_MODELS", dict(models._MODELS))
    models.register_model(Stiffer)
    assert get_method("pd").schema()["model"].choices == ("bond", "lps", "stiffer")
    problem = make_problem("plate_tension", {}, Material(E=1.0, nu=1.0 / 3.0))
    bond = solvers.build_system(problem, 0.1, DEFAULTS)
    new = solvers.build_system(problem, 0.1, {**DEFAULTS, "model": "stiffer"})
    assert isinstance(new.model, Stiffer) and "stiffer" in new.notes
    u = 1e-4 * np.random.default_rng(0).standard_normal(bond.x.shape)
    f_bond = solvers.ExplicitPD(bond).forces(u, u, 0.0, 1.0).internal
    f_new = solvers.ExplicitPD(new).forces(u, u, 0.0, 1.0).internal
    assert np.allclose(f_new, 2.0 * f_bond, rtol=1e-14, atol=0.0)
    u_bond, _ = solvers.static_solve(bond)
    u_new, _ = solvers.static_solve(new)
    assert np.allclose(u_new, 0.5 * u_bond, rtol=1e-10, atol=1e-14 * np.abs(u_bond).max())


def test_model_refusals_name_the_key_and_what_works():
    # at load (``pd.method.check``), before any particle is built
    plate = {"problem": {"name": "plate_tension"}, "material": {"nu": 0.3}, "nodes": {"spacing": 0.1},
             "method": {"name": "pd"}}
    with pytest.raises(SceneError) as err:
        scene_from_dict(plate)
    assert str(err.value).startswith("material.nu = 0.3 cannot be represented by bond-based peridynamics")
    scene_from_dict({**plate, "method": {"name": "pd", "model": "lps"}})  # LPS takes any nu
    bar = make_problem("bar_1d")
    with pytest.raises(SceneError) as err:
        solvers.build_system(bar, 0.05, {**DEFAULTS, "model": "lps"})
    assert str(err.value) == ("method.model = 'lps' is not available in 1D; allowed: \"bond\" for 1D problems "
                              "(LPS is implemented in 2D and 3D)")
    crack = make_problem("plate_center_crack", {"H": 1.0}, Material(E=1.0, nu=0.3))
    system = solvers.build_system(crack, 0.1, {**DEFAULTS, "model": "lps"})
    with pytest.raises(SolveError) as err:
        solvers.sequential_fracture(system, solvers.Fracture.of(system, {"G0": 1e-5}), lambda h: False)
    assert str(err.value) == ("static fracture (sequentially linear bond breaking) is implemented for "
                              "method.model = 'bond'; use effects.dynamics for LPS fracture")


def test_no_breaking_variant_is_compiled_in_without_the_fracture_effect(monkeypatch):
    """The models ask for the breaking kernels only when the state carries the fracture flags."""
    for module, name in ((pmb_module, "pmb_kernel"), (lps_module, "lps_dilatation_kernel"),
                         (lps_module, "lps_force_kernel")):
        factory = getattr(module, name)

        def guarded(dim, breaking, factory=factory):
            if breaking:
                raise AssertionError("bond-breaking code ran")
            return factory(dim, breaking)

        monkeypatch.setattr(module, name, guarded)
    crack = {"name": "plate_center_crack", "H": 1.0}

    def scene(model: dict, material: dict, effects: dict) -> dict:
        return {"problem": crack, "nodes": {"spacing": 0.1}, "method": {"name": "pd", **model}, "material": material,
                "effects": effects, "outputs": {"norms": [], "fields": ["u"], "vtu": False}}

    for model, material in (({}, {}), ({"model": "lps"}, {"nu": 0.3})):
        ok = run_scene(scene_from_dict(scene(model, material, {"dynamics": {"t_end": 2.0}})))
        assert ok["status"] == "ok", ok.get("error")
        bad = run_scene(scene_from_dict(scene(model, material, {"dynamics": {"t_end": 2.0},
                                                                 "fracture": {"G0": 1e-5}})))
        assert bad["status"] == "failed" and "bond-breaking code ran" in bad["error"]


def test_a_model_that_leaves_an_abstract_method_is_refused_at_registration():
    from meshverify.pd.models import PDModel, register_model
    from meshverify.pd.pmb import BondBased

    class NoStiffness(PDModel):
        name = "no_stiffness"

        @classmethod
        def build(cls, material, lattice):
            return cls({})

        def forces(self, x, u, state):
            return state.f, state.w

    with pytest.raises(TypeError, match="'no_stiffness' does not implement stiffness"):
        register_model(NoStiffness)
    assert not BondBased.__abstractmethods__  # the built-ins implement all three
