"""The contact effect alone: elastic impact of the Taylor bar geometry at 10 m/s on the rigid wall.

Copper bar L = 32.4 mm, R = 3.2 mm, E = 117 GPa, nu = 0.35, rho = 8930, plasticity off, 5 x 50
axisymmetric mean-dilatation Q4 (the FEM reference; about 600 steps, a few seconds). Theory:

- laterally confined (u_r = 0 on R = R0, uniaxial strain): wall stress rho c_d v with
  c_d = sqrt((lam + 2 mu) / rho) = 4586 m/s -> 409.5 MPa, contact 2 L / c_d = 14.13 us;
- free: one-dimensional bar theory rho c_0 v, c_0 = sqrt(E / rho) -> 323.2 MPa, 2 L / c_0 = 17.9 us
  (radial inertia spreads the front: the independent 10 x 100 code measured 314.5 +- 36 MPa mean
  and 18.2 us, issue 14).

The wall stress plateau is the slope of the wall's cumulative impulse over the middle half of the
contact, divided by pi R^2. Tolerances (from the 5 x 50 measurement, against theory): plateau 1 %
confined / 2 % free (measured 0.05 % / 0.4 %); contact end 2 % confined (measured +0.9 %: the front
is spread over about one element, h / c_d = 1 % of the duration) and 5 % free (measured +2.8 %,
radial inertia: the independent code is +1.7 % at 10 x 100).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

fem = pytest.importorskip("fem_reference.explicit")

E, NU, RHO, L, R, V = 117e9, 0.35, 8930.0, 32.4e-3, 3.2e-3, 10.0
LAM, MU = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))
C_D, C_0 = math.sqrt((LAM + 2 * MU) / RHO), math.sqrt(E / RHO)
N_R = 5


def _impact(confined: bool) -> dict:
    r = fem.bar_impact(R0=R, L0=L, v0=V, n_r=N_R, E=E, nu=NU, rho=RHO, plasticity=None,
                       contact={"point": [0.0, 0.0], "normal": [0.0, 1.0]}, t_end=25e-6, confined=confined,
                       cfl=0.9, n_samples=500)
    wall, h = r["wall"], r["trajectory"].history
    t, imp = h["t"], h["impulse"]
    a, b = np.searchsorted(t, [0.25 * wall.t_last, 0.75 * wall.t_last])
    area = math.pi * R**2
    return {"plateau": (imp[b] - imp[a]) / (t[b] - t[a]) / area, "t_end": wall.t_last,
            "mean": wall.impulse / (wall.t_last - wall.t_first) / area, "history": h, "result": r}


@pytest.fixture(scope="module")
def confined():
    return _impact(True)


@pytest.fixture(scope="module")
def free():
    return _impact(False)


def test_theory_values():
    assert math.isclose(RHO * C_D * V, 409.5e6, rel_tol=1e-3)
    assert math.isclose(2 * L / C_D, 14.13e-6, rel_tol=1e-3)
    assert math.isclose(RHO * C_0 * V, 323.2e6, rel_tol=1e-3)
    assert math.isclose(2 * L / C_0, 17.9e-6, rel_tol=2e-3)


def test_confined_wall_stress_is_rho_cd_v_for_2L_over_cd(confined):
    assert abs(confined["plateau"] / (RHO * C_D * V) - 1) < 0.01, confined["plateau"]
    assert abs(confined["t_end"] / (2 * L / C_D) - 1) < 0.02, confined["t_end"]


def test_free_wall_stress_is_near_rho_c0_v_for_about_2L_over_c0(free):
    assert abs(free["plateau"] / (RHO * C_0 * V) - 1) < 0.02, free["plateau"]
    assert abs(free["t_end"] / (2 * L / C_0) - 1) < 0.05, free["t_end"]
    # the mean over the whole contact, within the independent code's band 314.5 +- 36 MPa
    assert 278.5e6 < free["mean"] < 350.5e6, free["mean"]


@pytest.mark.parametrize("case", ["confined", "free"])
def test_energy_closes_with_the_contact_loss_of_the_face_layer(case, request):
    """The kinematic wall stops the face nodes inelastically: it removes their kinetic energy, the
    face layer's share of the mass, 1 / (2 n_z) of the lumped mass for Q4 (0.01 here), and nothing
    else; with that counted the balance closes."""
    d = request.getfixturevalue(case)
    h = d["history"]
    e0 = h["kinetic"][0]
    loss = -h["constraint_work"][-1] / e0
    n_z = d["result"]["n_z"]
    assert abs(loss - 1 / (2 * n_z)) < 0.01 / (2 * n_z), loss
    assert abs(h["balance"][-1] - h["balance"][0]) / e0 < 1e-3
    # elastic: the bar leaves the wall (rebounds) with most of its speed
    m, v = d["result"]["model"].mass, d["result"]["v"]
    assert np.sum(m * v[:, 1]) / np.sum(m) > 0.9 * V
