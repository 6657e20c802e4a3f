"""The shared explicit integrator (meshverify.dynamics.integrate): the up-front refusal of a step
above the stable one, the stability monitor for a body that starts at rest (issue 15), and the one
loop of the fixed and the variable step (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.dynamics import Forces, integrate
from meshverify.errors import SolveError


class _Chain:
    """n unit masses joined by unit springs (free-free), a constant force on the last one.
    K is the path Laplacian, omega_max^2 = 2 - 2 cos(pi (n-1)/n), dt_crit = 2 / omega_max (exact)."""

    def __init__(self, n: int = 8, force: float = 1.0):
        self.mass = np.ones(n)
        self.K = np.diag(np.r_[1.0, 2.0 * np.ones(n - 2), 1.0]) - np.eye(n, k=1) - np.eye(n, k=-1)
        self.f = np.zeros((n, 1))
        self.f[-1, 0] = force

    def forces(self, u, v, t, dt):
        ku = self.K @ u
        return Forces(-ku, self.f.copy(), 0.5 * float(np.sum(u * ku)))

    def critical_dt(self):
        return 2.0 / np.sqrt(np.max(np.linalg.eigvalsh(self.K)))


@pytest.mark.parametrize("ratio", [1.02, 1.1, 3.0, 5.7])
def test_a_step_above_the_stable_one_is_refused_before_the_first_step(ratio):
    model = _Chain()
    dtc = model.critical_dt()
    with pytest.raises(SolveError) as e:
        integrate(model, np.zeros((8, 1)), np.zeros((8, 1)), ratio * dtc, 50 * dtc)
    assert str(e.value).startswith("explicit run refused before the first step: ")
    assert f"is {ratio:.3g} times the stable step {dtc:.4g}" in str(e.value)


def test_the_stable_step_itself_runs_and_keeps_the_balance():
    model = _Chain()
    dtc = model.critical_dt()
    traj = integrate(model, np.zeros((8, 1)), np.zeros((8, 1)), 0.9 * dtc, 200 * dtc)
    h = traj.history
    work = h["external_work"][-1]
    assert work > 0 and abs(h["balance"][-1] - h["balance"][0]) < 1e-2 * work


@pytest.mark.parametrize("ratio, steps", [(5.7, 3), (3.0, 6), (1.5, 25)])
def test_the_monitor_stops_growth_from_rest_in_a_short_run(ratio, steps):
    """Without the up-front refusal: a body at rest under a load, a run of a few steps, so the
    monitor's check at the last step is its first one (no earlier size to compare with)."""
    model = _Chain()
    dtc = model.critical_dt()
    with pytest.raises(SolveError, match=f"is {ratio:.3g} times the stable step"):
        integrate(model, np.zeros((8, 1)), np.zeros((8, 1)), ratio * dtc, steps * ratio * dtc,
                  refuse_unstable=False)


def test_the_fixed_step_is_the_variable_step_that_never_changes():
    """One loop, two step rules: the variable step on a model whose stable step is constant, capped at
    the fixed step, takes the same steps and samples the same times as the fixed step (t_k = k dt
    there, a running sum here: equal to round-off), with the step in its own history column."""
    model = _Chain()
    dt = 0.5 * model.critical_dt()
    v0 = np.linspace(-1.0, 1.0, 8)[:, None]
    fixed = integrate(model, np.zeros((8, 1)), v0, dt, 40 * dt, n_samples=10, frames=4)
    variable = integrate(model, np.zeros((8, 1)), v0, dt, 40 * dt, n_samples=10, frames=4, adapt=1.0)
    assert fixed.steps == variable.steps == 40 and "dt" not in fixed.history
    assert np.allclose(variable.history["dt"], dt, rtol=1e-12, atol=0)
    assert [f[0] for f in fixed.frames] == pytest.approx([f[0] for f in variable.frames], rel=1e-12, abs=0)
    for name, column in fixed.history.items():
        assert np.allclose(column, variable.history[name], rtol=1e-12, atol=1e-12), name
    assert np.allclose(fixed.u, variable.u, rtol=0, atol=1e-12) and np.allclose(fixed.v, variable.v, rtol=0, atol=1e-12)
