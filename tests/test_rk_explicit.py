"""Explicit-RKPM operators (meshverify.rk.explicit): linear completeness, volumes, integration
constraint, hoop terms and spurious low-energy modes on the Taylor bar's cross-section.

Runs in about 15 s (the shape functions and one dense 624-dof eigenproblem per scheme)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl

from meshverify.geometry import QuadDomain
from meshverify.integration.gauss import gauss_rule
from meshverify.integration.scni import scni_rule
from meshverify.nodes import make_nodes
from meshverify.rk.explicit import (
    _full_options,
    _shape_fn,
    elastic_D,
    linear_stiffness,
    rk_operators,
    row_sum_mass,
    voigt_operators,
)

INTEGRATIONS = ("gauss", "dni", "scni", "mscni")  # the builtin schemes; every one has an explicit form

R0, L0, H = 3.2, 32.4, 0.64  # the Taylor bar's cross-section (mm), 6 x 51 nodes
E, NU = 117e3, 0.35  # MPa
DOMAIN = QuadDomain.box(0.0, R0, 0.0, L0)


@pytest.fixture(scope="module", params=["grid", "perturbed"])
def nodes(request):
    return make_nodes(DOMAIN, request.param, H, jitter=0.3, seed=1)


_CACHE: dict = {}


def ops_of(nodes, integration, axisymmetric, **opts):
    key = (id(nodes), integration, axisymmetric, tuple(sorted(opts.items())))
    if key not in _CACHE:
        _CACHE[key] = rk_operators(DOMAIN, nodes, {"integration": integration, **opts}, axisymmetric, E=E, nu=NU,
                                   rho=8.93e-9)
    return _CACHE[key]


@pytest.mark.parametrize("axisymmetric", [False, True])
@pytest.mark.parametrize("integration", INTEGRATIONS)
def test_linear_field_gives_exact_deformation_gradient(nodes, integration, axisymmetric):
    """u = A X  ->  F = I + A at every point; axisymmetric u_r = a r  ->  F_thth = 1 + a (hoop)."""
    ops = ops_of(nodes, integration, axisymmetric)
    A = np.array([[0.013, -0.021], [0.034, -0.017]])
    d = nodes.points @ A.T  # nodal coefficients of the linear field (RK reproduces it)
    grad = np.stack([ops.Bx @ d, ops.By @ d], axis=2)  # (q, 2, 2), [:, i, j] = d u_i / d X_j
    assert np.abs(grad - A[None]).max() < 1e-13
    if axisymmetric:
        a = 0.027
        hoop = ops.hoop @ (a * nodes.points[:, 0])
        assert np.abs(hoop - a).max() < 1e-13
        # the engine's own hoop term Phi / R (Bx on the axis) is the same operator
        R = ops.points[:, 0]
        on_axis = R <= 0.0
        assert np.all(R >= 0.0) and (integration == "dni") == bool(on_axis.any())
        engine = ops.Phi.multiply(1.0 / np.where(on_axis, 1.0, R)[:, None]).tocsr()
        engine = engine.multiply((~on_axis)[:, None]) + ops.Bx.multiply(on_axis[:, None])
        assert abs(engine - ops.hoop).max() < 1e-12 * abs(ops.hoop).max()


@pytest.mark.parametrize("axisymmetric", [False, True])
@pytest.mark.parametrize("integration", INTEGRATIONS)
def test_weights_tile_the_volume(nodes, integration, axisymmetric):
    """sum w_q = area R0 L0, or 2 pi int r dA = pi R0^2 L0 (the cylinder's volume), to round-off;
    the nodal volumes (lumped mass) too."""
    ops = ops_of(nodes, integration, axisymmetric)
    exact = np.pi * R0**2 * L0 if axisymmetric else R0 * L0
    assert abs(ops.weights.sum() / exact - 1.0) < 1e-13
    assert abs(ops.volumes.sum() / exact - 1.0) < 1e-13
    assert np.all(ops.weights > 0) and np.all(ops.mass > 0)


def test_plane_scni_is_the_static_scni(nodes):
    """omega = 1 smoothing = integration.scni.scni_rule (the static path) to round-off."""
    ops = ops_of(nodes, "scni", False)
    ref = scni_rule(DOMAIN, nodes, _shape_fn(_full_options({}), nodes), n_edge=2).domain
    scale = abs(ref.Bx).max()
    assert abs(ops.Bx - ref.Bx).max() < 1e-13 * scale and abs(ops.By - ref.By).max() < 1e-13 * scale
    np.testing.assert_allclose(ops.weights, ref.weights, rtol=1e-14)


@pytest.mark.parametrize("axisymmetric", [False, True])
def test_integration_constraint(nodes, axisymmetric):
    """A constant equilibrated stress (plane: any; axisymmetric: s_rr = s_thth, s_rz = 0) gives zero
    internal force on every node whose support does not reach a loaded boundary (the axis carries
    no boundary term, 2 pi r = 0): sum_q w_q E_q^T sigma = 0 there. SCNI and MSCNI meet it to
    round-off (the area term of b~_r and the hoop h~ share their quadrature); DNI fails by 10-30 %
    (measured 0.12 to 0.28; only plane strain on the regular grid passes, by symmetry), Gauss by
    5e-6 (grid) to 4e-3 (perturbed). Figures measured, bounds stated with margin."""
    X = nodes.points
    a = 2.0 * H  # the support radius
    inner = (X[:, 0] < R0 - a) & (X[:, 1] > a) & (X[:, 1] < L0 - a)
    if not axisymmetric:
        inner &= X[:, 0] > a
    sig = np.array([1.0, -0.7, 1.0, 0.0]) if axisymmetric else np.array([1.0, -0.7, 0.3])
    residual = {}
    for integration in INTEGRATIONS:
        ops = ops_of(nodes, integration, axisymmetric)
        f = sum(e.T @ (ops.weights * s) for e, s in zip(voigt_operators(ops.Bx, ops.By, ops.hoop), sig, strict=True))
        n = len(X)
        residual[integration] = np.abs(np.r_[f[:n][inner], f[n:][inner]]).max() / np.abs(f).max()
    assert residual["scni"] < 1e-14 and residual["mscni"] < 1e-14
    if axisymmetric or nodes.kind == "perturbed":  # plane DNI on the regular grid: exact by symmetry (7e-14)
        assert residual["dni"] > 0.05
    assert residual["gauss"] < 1e-2
    if nodes.kind == "grid":
        assert residual["gauss"] < 1e-4


def test_mscni_stabilisation_leaves_linear_fields_alone(nodes):
    """K_stab d = 0 for linear d (E_S = E_L for linear fields; in axisymmetry the fields with constant
    strain, u_r = a r, u_z = c + e r + f z), K_stab symmetric."""
    for axisymmetric in (False, True):
        K = ops_of(nodes, "mscni", axisymmetric).K_stab
        X = nodes.points
        d = np.r_[0.01 * X[:, 0] + (0.0 if axisymmetric else 0.02) * X[:, 1], 0.2 - 0.03 * X[:, 0] + 0.015 * X[:, 1]]
        assert np.abs(K @ d).max() < 1e-12 * abs(K).max() * np.abs(d).max()
        assert abs(K - K.T).max() < 1e-12 * abs(K).max()


def test_row_sum_mass_sign():
    """Why the lumped mass is the nodal volume: the row sums rho sum_q w_q phi_I(x_q) are positive for
    the linear basis (measured min 0.59 V_I) but negative near boundaries for the quadratic basis in
    axisymmetry (measured min -0.45 V_I with Gauss, -0.15 V_I with SCNI, on the regular grid)."""
    nodes = make_nodes(DOMAIN, "grid", H)
    for integration in ("gauss", "dni", "scni"):
        for axisymmetric in (False, True):
            lin = ops_of(nodes, integration, axisymmetric)
            assert (row_sum_mass(lin, 1.0) / lin.volumes).min() > 0.5
    quad = ops_of(nodes, "gauss", True, basis=2, support=3.0)
    m = row_sum_mass(quad, 1.0)
    assert m.min() < 0.0 and abs(m.sum() / quad.volumes.sum() - 1) < 1e-12


def _stability_ratios(nodes, axisymmetric):
    """Generalised eigenvalues r of K_scheme v = r K_ref v off the rigid modes, K = sum w E^T D E
    (+ K_stab): the tangent of the explicit internal force at u = 0; K_ref: the same shape functions
    on Gauss order 6 over cells of h/2."""
    D = elastic_D(E, NU, axisymmetric)
    ref = gauss_rule(DOMAIN, nodes, _shape_fn(_full_options({}), nodes), 6, None, 0.0, cell_size=H / 2).domain
    w = ref.weights * (2 * np.pi * ref.points[:, 0] if axisymmetric else 1.0)
    hoop = ref.Phi.multiply(1.0 / ref.points[:, [0]]).tocsr() if axisymmetric else None
    K_ref = linear_stiffness(voigt_operators(ref.Bx, ref.By, hoop), w, D).toarray()
    X = nodes.points
    one, zero = np.ones(len(X)), np.zeros(len(X))
    rigid = (np.r_[zero, one][:, None] if axisymmetric else
             np.column_stack([np.r_[one, zero], np.r_[zero, one], np.r_[-X[:, 1], X[:, 0]]]))
    Q = sl.null_space(rigid.T)
    out = {}
    for integration in INTEGRATIONS:
        ops = ops_of(nodes, integration, axisymmetric)
        K = linear_stiffness(voigt_operators(ops.Bx, ops.By, ops.hoop), ops.weights, D)
        if ops.K_stab is not None:
            K = K + ops.K_stab
        out[integration] = sl.eigh(Q.T @ K.toarray() @ Q, Q.T @ K_ref @ Q, eigvals_only=True)
    return out


@pytest.mark.parametrize("axisymmetric", [False, True])
def test_spurious_low_energy_modes(axisymmetric):
    """Stability ratio on the regular 6 x 51 grid of the bar (free body).

    Measured (plane / axisymmetric): r_min gauss 0.99 / 0.56, DNI 4.8e-3 / 4.3e-3, SCNI 2.8e-3 /
    3.2e-3, MSCNI 0.59 / 0.20. Modes with r < 0.1: DNI 15 / 29, SCNI 28 / 24, MSCNI 0 / 0.
    DNI and SCNI both have near-free checkerboard modes on a regular grid (Puso et al. 2008), with
    SCNI's r_min even slightly lower, so the check is DNI (and SCNI) against MSCNI and Gauss:
    the sub-cell stabilisation lifts r_min by more than 40x. DNI over-stiffens other patterns
    (r_max 2.3 / 2.5), the smoothed schemes never exceed 1 (measured 1 + 2e-6: K_ref is itself a quadrature)."""
    nodes = make_nodes(DOMAIN, "grid", H)
    r = _stability_ratios(nodes, axisymmetric)
    for name in INTEGRATIONS:
        assert r[name][0] > -1e-9
    assert r["dni"][0] < 1e-2 and r["scni"][0] < 1e-2
    assert r["mscni"][0] > 40 * r["dni"][0] and r["mscni"][0] > 40 * r["scni"][0]
    assert r["mscni"][0] > 0.1 and r["gauss"][0] > 0.5
    assert np.sum(r["dni"] < 0.1) >= 10 and np.sum(r["mscni"] < 0.1) == 0
    assert r["dni"][-1] > 2.0 and r["scni"][-1] < 1.0 + 1e-5 and r["mscni"][-1] < 1.0 + 1e-5


# ---- (c) elastic explicit runs through the shared engine --------------------------------------------
WALL = {"point": [0.0, 0.0], "normal": [0.0, 1.0], "lift_off": True}


@pytest.mark.parametrize("integration", INTEGRATIONS)
def test_confined_elastic_impact(integration):
    """Copper bar (L0 = 32.4 mm, R0 = 3.2 mm), laterally confined (u_r = 0 on R = R0: 1D strain),
    plasticity off, at 10 m/s onto the frictionless wall, 5 x 50 axisymmetric, to 25 us.
    Theory: contact lasts 2 L0 / c_d = 14.131 us and the mean wall stress is rho c_d v = 409.5 MPa
    (c_d = sqrt((lambda + 2 mu) / rho)). Measured: contact 14.32-14.36 us (+1.4 to 1.6 %; 10 x 100 SCNI
    14.249, +0.8 %), mean stress 395.7-397.2 MPa (-3.0 to -3.4 %; 10 x 100 SCNI 401.5, -2.0 %),
    energy-balance drift 1.1e-3 to 2.0e-3 of the initial kinetic energy, rebound kinetic energy
    95.4-95.9 % (the rest rings on as elastic waves). Tolerances: 2.5 %, 5 %, 5e-3, > 90 %."""
    from meshverify.rk.explicit import bar_impact_rk

    r = bar_impact_rk(v0=10.0, n_r=5, contact=WALL, t_end=25e-6, confined=True,
                      opts={"integration": integration})
    E_, nu, rho = 117e9, 0.35, 8930.0
    lam, mu = E_ * nu / ((1 + nu) * (1 - 2 * nu)), E_ / (2 * (1 + nu))
    c_d = np.sqrt((lam + 2 * mu) / rho)
    wall = r["wall"]
    duration = wall.t_last - wall.t_first
    stress = wall.impulse / duration / (np.pi * 3.2e-3**2)
    assert abs(duration / (2 * 32.4e-3 / c_d) - 1) < 0.025
    assert abs(stress / (rho * c_d * 10.0) - 1) < 0.05
    traj = r["trajectory"]
    assert traj.energy_drift < 5e-3
    assert r["energies"]["kinetic"] > 0.9 * r["energy0"]
    assert np.all(traj.history["top_vz"][-5:] > 0)  # the bar flies back


def test_over_large_step_is_stopped():
    """A fixed step 5x the engine's stable step (its Gershgorin bound, 4.91e-8 s here) is stopped by the
    monitor (stability monitor or an inverted point, both SolveError naming the step ratio), never NaNs.
    Measured: the bound is conservative for RK's wide stencils: SCNI still runs at 3x (balance drift
    1.4 %) and is stopped at 4x (step 10) and 6x (det F < 0 at step 5)."""
    from meshverify.errors import SolveError
    from meshverify.rk.explicit import bar_impact_rk

    with pytest.raises(SolveError, match="times the stable step"):
        bar_impact_rk(v0=10.0, n_r=5, contact=WALL, t_end=20e-6, dt=5 * 4.9e-8, opts={"integration": "scni"})
