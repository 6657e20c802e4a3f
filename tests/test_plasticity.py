"""J2 material update (meshverify.solid.j2): point tests against closed forms.

1. uniaxial stress, load / unload / reload / reverse, against the closed-form 1D elastic-plastic
   response with linear isotropic hardening, in the kernel's integrated strain e = sum dD_11;
2. rigid rotation of a stressed point (Hughes-Winget is exact for a rotation about a fixed axis);
3. plane-strain and axisymmetric out-of-plane stress;
4. plastic dissipation over a strain cycle against the closed-form loop area.
Runs in a few seconds.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.solid.j2 import elastic_energy_density, j2_update, von_mises

E, NU, SY, H = 117.0e9, 0.35, 0.4e9, 0.1e9  # copper of the Taylor bar (Pa)
EPS_Y = SY / E


def _step(F_old, F_new, sigma, eps_p, sy=SY, h=H):
    """One kernel call on copies; returns (sigma, eps_p, P, dissipation), each for q points."""
    s, e = sigma.copy(), eps_p.copy()
    P = np.empty_like(s)
    D = np.empty(len(e))
    j2_update(F_old, F_new, s, e, E, NU, sy, h, P, D)
    return s, e, P, D


def _diag(l1, l2):
    return np.diag([l1, l2, l2])[None].astype(float)


def _uniaxial_run(lam1_path):
    """Drive F = diag(lam1, lam2, lam2) along the prescribed axial stretches, the lateral stretch lam2
    solved by secant iterations each step so that sigma_22 = sigma_33 = 0.

    Returns e (integrated dD_11, the kernel's axial strain), sigma_11, eps_p, the largest |sigma_22|
    left by the solve, the dissipation per step, and J per step; arrays of length len(lam1_path).
    """
    n = len(lam1_path)
    sigma = np.zeros((1, 3, 3))
    eps_p = np.zeros(1)
    lam2 = 1.0
    e_acc, out_e, out_s, out_p, out_d, out_J = 0.0, [0.0], [0.0], [0.0], [0.0], [1.0]
    worst = 0.0
    for k in range(1, n):
        a, b = lam1_path[k - 1], lam1_path[k]
        d11 = (b - a) / (0.5 * (a + b))
        e_acc += d11
        F_old = _diag(a, lam2)

        def residual(d22, F_old=F_old, b=b, lam2=lam2, sigma=sigma, eps_p=eps_p):
            l2 = lam2 * (2.0 + d22) / (2.0 - d22)  # so that (l2 - lam2) / mid = d22 exactly
            s, e, _, D = _step(F_old, _diag(b, l2), sigma, eps_p)
            return s[0, 1, 1], l2, s, e, D

        x0, x1 = -NU * d11, -0.5 * d11
        g0 = residual(x0)[0]
        r = residual(x1)
        for _ in range(60):
            g1 = r[0]
            if g1 == 0.0 or g1 == g0 or abs(g1) < 1e-7:  # 1e-7 Pa = 2.5e-16 sigma_y
                break
            x0, x1, g0 = x1, x1 - g1 * (x1 - x0) / (g1 - g0), g1
            r = residual(x1)
        g1, lam2, sigma, eps_p, D = r
        worst = max(worst, abs(g1), abs(sigma[0, 2, 2]))
        out_e.append(e_acc)
        out_s.append(sigma[0, 0, 0])
        out_p.append(eps_p[0])
        out_d.append(D[0])
        out_J.append(b * lam2 * lam2)
    return (np.array(out_e), np.array(out_s), np.array(out_p), worst, np.array(out_d), np.array(out_J))


class _ClosedForm1D:
    """Rate-independent 1D plasticity with linear isotropic hardening, exact along a piecewise
    monotone strain path (Simo & Hughes 1998, sec. 1.3): elastic while |sigma| < sigma_y(alpha),
    then dsigma = E H / (E + H) de and dalpha = E / (E + H) |de|; the work int sigma de is exact
    (trapezoid between the breakpoints of a piecewise-linear sigma(e))."""

    def __init__(self):
        self.e, self.sigma, self.alpha, self.work = 0.0, 0.0, 0.0, 0.0

    def go(self, e1):
        e0, s0, a0 = self.e, self.sigma, self.alpha
        if e1 == e0:
            return
        sgn = 1.0 if e1 > e0 else -1.0
        sy = SY + H * a0
        s_trial = s0 + E * (e1 - e0)
        if sgn * s_trial <= sy:
            self.sigma = s_trial
            self.work += 0.5 * (s0 + s_trial) * (e1 - e0)
        else:
            ey = e0 + (sgn * sy - s0) / E
            s1 = sgn * sy + E * H / (E + H) * (e1 - ey)
            self.sigma = s1
            self.alpha = a0 + sgn * (e1 - ey) * E / (E + H)
            self.work += 0.5 * (s0 + sgn * sy) * (ey - e0) + 0.5 * (sgn * sy + s1) * (e1 - ey)
        self.e = e1


def _path(turns, steps):
    """Axial stretches lam1 = exp(e_target), linear in lam1 within each monotone segment."""
    lam = [np.array([1.0])]
    targets = np.exp(np.asarray(turns, dtype=float))
    for a, b in zip(targets[:-1], targets[1:], strict=True):
        lam.append(np.linspace(a, b, steps + 1)[1:])
    return np.concatenate(lam)


def _closed_form_along(e):
    cf = _ClosedForm1D()
    s, a, w = [0.0], [0.0], [0.0]
    for ek in e[1:]:
        cf.go(ek)
        s.append(cf.sigma)
        a.append(cf.alpha)
        w.append(cf.work)
    return np.array(s), np.array(a), np.array(w)


@pytest.mark.parametrize(
    "turns, steps",
    [
        ([0, 3 * EPS_Y, EPS_Y, 4 * EPS_Y, -4 * EPS_Y], 200),  # load, unload, reload, reverse
        ([0, 0.1, 0.05, -0.1], 100),  # the same at 10 % strain (about 30 eps_y)
    ],
)
def test_uniaxial_against_closed_form(turns, steps):
    lam1 = _path(turns, steps)
    e, s11, ep, worst, _, _ = _uniaxial_run(lam1)
    s_cf, a_cf, _ = _closed_form_along(e)
    assert worst <= 1e-12 * SY  # the lateral stresses are zero to round-off
    err_s = np.max(np.abs(s11 - s_cf)) / SY
    err_p = np.max(np.abs(ep - a_cf)) / max(a_cf.max(), EPS_Y)
    # measured: sigma_11 1.8e-13 sigma_y and eps_p 5e-15 (small path), 1.3e-13 and 8e-16 (10 % path),
    # lateral stress left 1.8e-13 sigma_y: radial return is exact for proportional loading with
    # linear hardening, so only round-off (dD round-off times the moduli) is left
    assert err_s < 1e-12 and err_p < 1e-12, (err_s, err_p)
    # the path really went plastic in both directions and unloaded elastically
    assert s11.min() < -SY and s11.max() > SY and a_cf[-1] > 3 * EPS_Y


def test_integrated_strain_is_log_strain_to_second_order():
    """e = sum 2 (b - a) / (a + b) = sum 2 artanh(x) - 2 x^3 / 3 - ..., x = (b - a) / (b + a), so
    e - ln(lam1) = O(increment^2) over a path: halving the step quarters the error."""
    errs = []
    for n in (50, 100, 200):
        lam1 = np.linspace(1.0, np.exp(0.2), n + 1)
        d = (lam1[1:] - lam1[:-1]) / (0.5 * (lam1[1:] + lam1[:-1]))
        x = (lam1[1:] - lam1[:-1]) / (lam1[1:] + lam1[:-1])
        err = np.sum(d) - np.log(lam1[-1])
        # the leading term of the series, -2/3 sum x^3, to fifth order
        assert abs(err + 2.0 / 3.0 * np.sum(x**3)) < np.sum(x**5)
        errs.append(abs(err))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(np.abs(ratios - 4.0) < 0.05), ratios
    # and the kernel's own strain increment is exactly this one: the axial plastic run above
    e, s11, _, _, _, _ = _uniaxial_run(np.linspace(1.0, 1.0 + 0.5 * EPS_Y, 11))
    assert abs(s11[-1] - E * e[-1]) < 1e-12 * SY


def _rot(axis, theta):
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def _stressed_point(q_over_sy):
    """A deviatoric + hydrostatic stress with von Mises q = q_over_sy * SY, not coaxial with anything."""
    s = np.array([[1.0, 0.4, -0.3], [0.4, -0.2, 0.5], [-0.3, 0.5, -0.8]])
    s -= np.trace(s) / 3 * np.eye(3)
    s *= q_over_sy * SY / np.sqrt(1.5 * np.sum(s * s))
    return s + 0.3 * SY * np.eye(3)


def _invariants(sig):
    s = sig - np.trace(sig) / 3 * np.eye(3)
    return np.array([np.trace(sig), np.sqrt(1.5 * np.sum(s * s)), np.linalg.det(s)])


@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 2, 3)])
@pytest.mark.parametrize("n_steps", [10, 100, 1000])
def test_rigid_rotation_is_exact(axis, n_steps):
    F0 = np.array([[1.01, 0.02, 0.0], [-0.01, 0.99, 0.03], [0.0, 0.01, 1.0]])
    for q_ratio in (0.8, 1.0):
        sig0 = _stressed_point(q_ratio)
        inv0 = _invariants(sig0)
        scale = np.array([SY, SY, SY**3])
        for total in (0.5 * np.pi, 2 * np.pi):
            sigma = sig0[None].copy()
            eps_p = np.zeros(1)
            P = np.empty((1, 3, 3))
            D = np.empty(1)
            F_old = F0[None].copy()
            qmax = 0.0
            for k in range(1, n_steps + 1):
                F_new = (_rot(axis, total * k / n_steps) @ F0)[None]
                j2_update(F_old, F_new, sigma, eps_p, E, NU, SY, H, P, D)
                F_old = F_new
                qmax = max(qmax, von_mises(sigma)[0])
            R = _rot(axis, total)
            err = np.max(np.abs(sigma[0] - R @ sig0 @ R.T)) / SY
            inv_err = np.max(np.abs(_invariants(sigma[0]) - inv0) / scale)
            # measured (python /tmp run over both axes, 10 / 100 / 1000 steps, 90 and 360 deg):
            # largest stress error 2.5e-13 sigma_y, largest invariant error 3.2e-13, not growing
            # with the number of steps: the Cayley rotation is exact, what is left is round-off of
            # dD (about 1e-16) times the moduli (lambda / sigma_y = 430)
            assert err < 2e-12, (q_ratio, total, err)
            assert inv_err < 2e-12, inv_err
            assert qmax <= SY * (1 + 1e-12)
            if q_ratio < 1.0:
                assert eps_p[0] == 0.0 and D[0] == 0.0
            else:  # at yield round-off may cross the surface, by a round-off amount only:
                assert eps_p[0] < 1e-14  # measured at most 6e-16 (eps_y = 3.4e-3)


def test_forward_euler_spin_would_drift():
    """The contrast that justifies Hughes-Winget: a first-order spin update sigma + dW sigma - sigma dW
    grows q by (1 + theta^2) per step; Hughes-Winget leaves it alone (test above). This checks the
    test's own power to fail: 100 steps of 90 degrees move q by > 1 % under the naive update."""
    sig = _stressed_point(0.8)
    dth = 0.5 * np.pi / 100
    W = np.array([[0, -dth, 0], [dth, 0, 0], [0, 0, 0]])
    for _ in range(100):
        sig = sig + W @ sig - sig @ W
    assert abs(_invariants(sig)[1] / (0.8 * SY) - 1) > 0.01


def _inplane_path(n, shear=0.3, stretch=0.2, spin=1.0):
    t = np.linspace(0, 1, n + 1)
    Fs = []
    for tk in t:
        U = np.array([[1 + stretch * tk, shear * tk, 0], [0.5 * shear * tk, 1 - 0.5 * stretch * tk, 0], [0, 0, 1.0]])
        Fs.append(_rot((0, 0, 1), spin * tk) @ U)
    return np.array(Fs)


def _run_path(Fs, sy=SY):
    sigma = np.zeros((1, 3, 3))
    eps_p = np.zeros(1)
    P = np.empty((1, 3, 3))
    D = np.empty(1)
    hist = []
    for k in range(1, len(Fs)):
        j2_update(Fs[k - 1][None], Fs[k][None], sigma, eps_p, E, NU, sy, H, P, D)
        hist.append(sigma[0].copy())
    return sigma[0], eps_p[0], P[0], np.array(hist)


def test_plane_strain_out_of_plane_stress():
    """Plane strain elastic: dD_33 = 0 exactly and the spin stays in plane, so the hypoelastic update
    gives sigma_33 = lambda tr dD accumulations = nu (sigma_11 + sigma_22) EXACTLY along any in-plane
    path (lambda = 2 nu (lambda + mu)), here 20 % stretch, 30 % shear and 1 rad of spin."""
    Fs = _inplane_path(200)
    sig, ep, P, hist = _run_path(Fs, sy=np.inf)
    rel = np.max(np.abs(hist[:, 2, 2] - NU * (hist[:, 0, 0] + hist[:, 1, 1]))) / np.max(np.abs(hist))
    assert rel < 1e-13, rel
    assert np.all(hist[:, 0, 2] == 0) and np.all(hist[:, 1, 2] == 0) and ep == 0.0
    J = np.linalg.det(Fs[-1])
    assert np.allclose(P, J * sig @ np.linalg.inv(Fs[-1]).T, rtol=1e-13, atol=1e-13 * abs(sig).max())
    # small strain, one step from rest: Hooke's law to O(strain^2)
    g = 1e-6 * np.array([[1.0, 0.3, 0], [0.7, -0.4, 0], [0, 0, 0]])
    s1 = _run_path(np.array([np.eye(3), np.eye(3) + g]), sy=np.inf)[0]
    eps = 0.5 * (g + g.T)
    lam, mu = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))
    hooke = lam * np.trace(eps) * np.eye(3) + 2 * mu * eps
    assert np.max(np.abs(s1 - hooke)) < 2e-6 * np.max(np.abs(hooke))
    # with plasticity the flow is isochoric and sigma_33 leaves the elastic relation
    sig_p, ep_p, _, _ = _run_path(Fs)
    assert ep_p > 0.1 and abs(von_mises(sig_p[None])[0] - (SY + H * ep_p)) < 1e-12 * SY


def test_axisymmetric_hoop_stress():
    """Axisymmetric (r, z, theta): F_33 = 1 + u_r / R. Elastic, sigma_33 - nu (sigma_11 + sigma_22) =
    E sum dD_33 exactly (the in-plane relation above plus the hoop strain), with dD_33 =
    2 (F33_n+1 - F33_n) / (F33_n+1 + F33_n); in small strain sigma_33 = lambda tr eps + 2 mu eps_33."""
    Fs = _inplane_path(200, spin=0.5)
    hoop = np.linspace(1.0, 1.15, len(Fs))
    Fs[:, 2, 2] = hoop
    sig, _, P, hist = _run_path(Fs, sy=np.inf)
    e33 = np.cumsum(2 * np.diff(hoop) / (hoop[1:] + hoop[:-1]))
    lhs = hist[:, 2, 2] - NU * (hist[:, 0, 0] + hist[:, 1, 1])
    assert np.max(np.abs(lhs - E * e33)) < 1e-13 * np.max(np.abs(hist))
    assert np.isclose(P[2, 2], np.linalg.det(Fs[-1]) * sig[2, 2] / hoop[-1], rtol=1e-14)
    g = 1e-6 * np.array([[1.0, 0.3, 0], [0.7, -0.4, 0], [0, 0, 0.6]])
    s1 = _run_path(np.array([np.eye(3), np.eye(3) + g]), sy=np.inf)[0]
    lam, mu = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))
    eps = 0.5 * (g + g.T)
    assert abs(s1[2, 2] - (lam * np.trace(eps) + 2 * mu * eps[2, 2])) < 2e-6 * abs(s1[2, 2])


def test_dissipation_equals_loop_area():
    """Strain cycle e: 0 -> 3 eps_y -> -3 eps_y -> 0 (plus a second cycle to 5 eps_y). In 1D,
    sigma de = d(sigma^2 / 2E) + sigma_y(alpha) dalpha, so the area int sigma de of the closed-form
    loop minus the elastic energy left at the end equals the plastic work sigma_y0 A + H A^2 / 2
    (A = accumulated plastic strain); the kernel's per-step dissipation (per reference volume, so
    divided by J) must add up to it to round-off."""
    turns = [0, 3 * EPS_Y, -3 * EPS_Y, 0, 5 * EPS_Y, -5 * EPS_Y, 0]
    lam1 = _path(turns, 150)
    e, s11, ep, _, D, J = _uniaxial_run(lam1)
    s_cf, a_cf, w_cf = _closed_form_along(e)
    area = w_cf[-1] - s_cf[-1] ** 2 / (2 * E)
    A = a_cf[-1]
    plastic_work = SY * A + 0.5 * H * A**2
    assert abs(area - plastic_work) < 1e-12 * plastic_work  # the closed form is self-consistent
    diss = np.sum(D / J)
    rel = abs(diss - area) / area
    assert rel < 1e-12, rel  # measured 1.2e-15
    assert area > 10 * SY * EPS_Y  # a real loop
    # the stored energy of the kernel's final stress is the 1D sigma^2 / 2E (times J)
    sig = np.zeros((1, 3, 3))
    sig[0, 0, 0] = s11[-1]
    F = _diag(lam1[-1], 1.0)
    assert np.isclose(elastic_energy_density(sig, F, E, NU)[0], lam1[-1] * s11[-1] ** 2 / (2 * E), rtol=1e-14)


def test_von_mises_of_known_states():
    sig = np.zeros((3, 3, 3))
    sig[0, 0, 0] = 2.0  # uniaxial: q = |sigma|
    sig[1] = 5.0 * np.eye(3)  # hydrostatic: q = 0
    sig[2, 0, 1] = sig[2, 1, 0] = 1.0  # pure shear: q = sqrt(3) tau
    assert np.allclose(von_mises(sig), [2.0, 0.0, np.sqrt(3.0)], atol=1e-15)


def test_many_points_in_parallel_match_one_by_one():
    """The prange over blocks of points: a batch gives the same answer as each point alone."""
    rng = np.random.default_rng(3)
    q = 300
    F_old = np.eye(3) + 0.01 * rng.standard_normal((q, 3, 3))
    F_new = F_old + 0.004 * rng.standard_normal((q, 3, 3))
    sig0 = 0.5 * SY * rng.standard_normal((q, 3, 3))
    sig0 = 0.5 * (sig0 + np.swapaxes(sig0, 1, 2))
    ep0 = rng.uniform(0, 0.1, q)
    s, e, P, D = _step(F_old, F_new, sig0, ep0)
    assert np.sum(e > ep0) > q // 4 and np.sum(e == ep0) > 0  # some points yield, some do not
    for p in (0, 63, 64, 65, 299):
        s1, e1, P1, D1 = _step(F_old[p : p + 1], F_new[p : p + 1], sig0[p : p + 1], ep0[p : p + 1])
        assert np.array_equal(s1[0], s[p]) and e1[0] == e[p] and np.array_equal(P1[0], P[p])
        assert D1[0] == D[p]
