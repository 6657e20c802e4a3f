"""SPH solid dynamics: the oscillating plate against scikit-fem, energy, the stability monitor,
tensile instability and its remedies, effects that run only when declared, outputs."""

from __future__ import annotations

import json

import meshio
import numpy as np
import pytest

from meshverify.errors import SceneError
from meshverify.kernels import SPH_KERNELS, sph_kernel
from meshverify.run import run_scene
from meshverify.scene import scene_from_dict
from meshverify.sph import solid


def _plate(n_thick: int, periods: float = 0.7, formulation: str = "total_lagrangian", **dynamics) -> dict:
    return {"name": "plate", "problem": {"name": "oscillating_plate", "periods": periods},
            "nodes": {"kind": "grid", "spacing": 0.02 / n_thick},
            "method": {"name": "sph", "formulation": formulation},
            "effects": {"dynamics": {"cfl": 0.8, **dynamics}}}


def _block(stress: float, formulation: str = "updated_lagrangian", t_end: float = 2.0, **effects) -> dict:
    # 40 x 40 periodic lattice, h = 1.3 dx, cubic spline, E = rho = 1, nu = 0.3 plane strain,
    # perturbation 1e-3 dx, no artificial viscosity unless asked, cfl 0.5 of h / c_p
    return {"name": "block", "problem": {"name": "tension_block", "stress": stress, "duration": t_end},
            "nodes": {"kind": "grid", "spacing": 0.025},
            "method": {"name": "sph", "formulation": formulation, "h_ratio": 1.3},
            "effects": {"dynamics": {"cfl": 0.5}, **effects}}


def _q(record: dict, name: str) -> float:
    assert record["status"] == "ok", record.get("error")
    return record["quantities"][name]["value"]


def test_compiled_kernels_match_the_shared_kernels():
    r = np.linspace(0.0, 3.2, 97)
    for name in SPH_KERNELS:
        code = solid.KERNEL_CODES[name]
        W, dW = sph_kernel(name, r, 1.0, 2)
        alpha = W[0] / solid._shape(code, 0.0)[0]
        got = np.array([solid._shape(code, q) for q in r]) * alpha
        assert np.allclose(got[:, 0], W, atol=1e-12) and np.allclose(got[:, 1], dW, atol=1e-12), name


@pytest.fixture(scope="module")
def fem_period() -> float:
    from fem_reference.dynamics import cantilever_modes

    return float(cantilever_modes(n_thick=8, plane="strain")["period"][0])


@pytest.fixture(scope="module")
def plate_runs() -> dict[int, dict]:
    """Total-Lagrangian runs at 5, 10, 20 particles through the thickness over 0.7 periods."""
    return {k: run_scene(scene_from_dict(_plate(k))) for k in (5, 10, 20)}


@pytest.mark.slow
def test_oscillating_plate_period_converges_to_the_fem_modal_period(fem_period, plate_runs):
    # total-Lagrangian, corrected gradients, plane strain in both. Measured: +21.9 %, +6.2 %, +2.1 %
    # at 5, 10, 20 particles through the thickness (an independent implementation: +22, +6.2, +2.1 %).
    n = np.array(sorted(plate_runs))
    errors = np.array([_q(plate_runs[k], "period") / fem_period - 1 for k in n])
    assert fem_period == pytest.approx(0.2552, rel=2e-3)
    assert np.all(errors > 0) and np.all(np.diff(errors) < 0)
    assert errors[-1] < 0.03
    rate = -np.polyfit(np.log(n), np.log(errors), 1)[0]
    assert 1.4 < rate < 2.2  # about second order (measured 1.70 over the three levels)


def test_tip_history_follows_the_fem_transient(plate_runs):
    # scikit-fem P2 Newmark (average acceleration) from the same first-mode velocity field;
    # measured peak tip displacement +5.1 % / +1.5 % and rms history difference 17.6 % / 5.9 %
    # at 10 / 20 particles through the thickness
    from fem_reference.dynamics import cantilever_transient
    from meshverify.problems import make_problem
    from meshverify.problems.oscillating_plate import first_mode_shape

    tip_velocity = 0.002 * make_problem("oscillating_plate").sound_speed
    t_end = plate_runs[20]["history"]["t"][-1]
    fem = cantilever_transient(lambda x: tip_velocity * first_mode_shape(x[:, 0], 0.2), t_end=t_end, n_thick=8)
    peak, diff = [], []
    for k in (10, 20):
        h = plate_runs[k]["history"]
        t, y = np.array(h["t"]), np.array(h["tip_uy"])
        yf = np.interp(t, fem["t"], fem["tip_uy"])
        peak.append(y.max() / yf.max() - 1)
        diff.append(np.sqrt(np.mean((y - yf) ** 2) / np.mean(yf**2)))
    assert 0 < peak[1] < peak[0] and peak[1] < 0.03
    assert diff[1] < diff[0] and diff[1] < 0.10


def test_plate_energy_over_ten_thousand_steps_and_the_records():
    record = run_scene(scene_from_dict(_plate(10, periods=1.35)))
    dyn = record["dynamics"]
    assert dyn["steps"] >= 10_000 and dyn["dt_ratio"] == pytest.approx(0.8)
    assert dyn["energy_drift"] < 1e-3  # measured 2e-5 (the issue asks for < 1 %)
    h = record["history"]
    assert set(h) >= {"t", "kinetic", "strain", "balance", "tip_uy"}
    assert record["effects"] == ["dynamics"] and record["timings"]["dynamics"] > 0
    # two crossings inside 1.35 periods: the period fit uses both
    assert _q(record, "period") == pytest.approx(0.2711, rel=5e-3)


def test_a_step_above_the_stable_one_is_stopped_with_a_diagnosis():
    ok = run_scene(scene_from_dict(_plate(5, periods=0.05)))
    dt_crit = ok["dynamics"]["dt_critical"]
    record = run_scene(scene_from_dict(_plate(5, periods=0.2, dt=1.5 * dt_crit)))
    assert record["status"] == "failed"
    assert "refused before the first step" in record["error"]
    assert "is 1.5 times the stable step" in record["error"] and "effects.dynamics.dt <=" in record["error"]
    # and just below the stable step the same run is fine
    assert run_scene(scene_from_dict(_plate(5, periods=0.2, dt=0.95 * dt_crit)))["status"] == "ok"


def test_tensile_instability_of_updated_lagrangian_sph(tmp_path):
    tension = run_scene(scene_from_dict(_block(0.01)), tmp_path / "t")
    # measured: 131x by t = 2 (9.1x by t = 1; independent: 9.7x), e-folding rate 4.44 over the
    # growth phase t in [0.63, 1.47] (independent: 4.2); the mode saturates near 150x after t = 1.6
    assert _q(tension, "growth_factor") > 10
    assert 3.5 < _q(tension, "growth_rate") < 5.5
    # the growing mode is the longitudinal pairing mode with wavelength 2 dx along one axis
    assert _q(tension, "mode_longitudinal") > 0.9
    assert max(_q(tension, "mode_kx"), _q(tension, "mode_ky")) == pytest.approx(1.0, abs=0.06)
    assert any("stability monitor" in n and "exponential growth" in n for n in tension["notes"])
    compression = run_scene(scene_from_dict(_block(-0.01)))
    assert _q(compression, "growth_factor") < 1.5  # measured 1.01
    total = run_scene(scene_from_dict(_block(0.01, formulation="total_lagrangian")))
    assert _q(total, "growth_factor") < 2.0  # measured 0.70
    assert total["effects"] == ["dynamics"]


def test_artificial_stress_removes_the_pairing_mode_but_a_transverse_mode_grows():
    record = run_scene(scene_from_dict(_block(0.01, artificial_stress={"epsilon": 0.3, "n": 4})))
    assert record["effects"] == ["artificial_stress", "dynamics"] and record["timings"]["artificial_stress"] > 0
    # measured: 15.5x by t = 2 (independent: 14x), the mode k = (pi/dx, 0) with particles moving
    # across k: the pairing mode is gone, this one is not
    assert _q(record, "mode_longitudinal") < 0.1
    assert max(_q(record, "mode_kx"), _q(record, "mode_ky")) == pytest.approx(1.0, abs=0.06)
    assert _q(record, "growth_factor") > 5


def test_artificial_viscosity_slows_the_growth():
    record = run_scene(scene_from_dict(_block(0.01, artificial_viscosity={"alpha": 1.0, "beta": 0.0})))
    assert record["effects"] == ["artificial_viscosity", "dynamics"]
    assert _q(record, "growth_factor") < 2.0  # measured 1.33 (independent: 1.2)


def test_undeclared_effects_never_run(monkeypatch):
    def boom(*args):
        raise AssertionError("an undeclared effect ran")

    monkeypatch.setattr(solid, "_ul_viscosity", boom)
    monkeypatch.setattr(solid, "_ul_artificial_stress", boom)
    record = run_scene(scene_from_dict(_block(0.01, t_end=0.2)))
    assert record["status"] == "ok" and record["effects"] == ["dynamics"]


def test_frames_history_and_fields_are_written(tmp_path):
    scene = _plate(5, periods=0.3)
    scene["outputs"] = {"fields": ["u", "velocity", "stress", "density"], "frames": 6}
    record = run_scene(scene_from_dict(scene), tmp_path)
    assert record["frames"]["count"] == 7  # t = 0 and six more
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "frames.xdmf")) as reader:
        points, _ = reader.read_points_cells()
        times = [reader.read_data(k)[0] for k in range(reader.num_steps)]
    assert len(points) == record["n_nodes"] and len(times) == 7 and times[0] == 0.0
    vtu = meshio.read(tmp_path / "fields.vtu")
    assert {"u", "velocity", "stress", "density"} <= set(vtu.point_data)
    assert (tmp_path / "history.png").stat().st_size > 1000
    assert json.loads((tmp_path / "result.json").read_text())["history"]["t"][0] == 0.0


@pytest.mark.parametrize("scene, key, text", [
    # refused at load: the plate is an explicit-only problem
    ({"effects": {}}, "effects.dynamics", "is required: problem 'oscillating_plate' is an explicit-only problem"),
    ({"method": {"name": "sph", "formulation": "total_lagrangian"},
      "effects": {"dynamics": {}, "artificial_stress": {}}}, "effects.artificial_stress", "updated-Lagrangian"),
    ({"method": {"name": "sph", "formulation": "eulerian"}}, "method.formulation", "total_lagrangian"),
])
def test_bad_sph_scenes_get_clear_messages(scene, key, text):
    d = {**_plate(5), **scene}
    with pytest.raises(SceneError) as err:
        run_scene(scene_from_dict(d))
    assert key in str(err.value) and text in str(err.value)


@pytest.mark.parametrize("effects, bounces", [
    ({}, False),
    ({"artificial_viscosity": {"alpha": 1.0, "beta": 1.0}}, False),
    ({"artificial_viscosity": {"alpha": 1.0, "beta": 1.0}, "artificial_stress": {"epsilon": 0.3, "n": 4}}, True),
])
def test_colliding_rings_bounce_back_only_with_artificial_stress(effects, bounces):
    # dx = 0.002 (1096 particles), t in [0, 2.5e-4]; measured mean x-velocity of the left ring at the
    # end over its initial +238 m/s: +0.16 (plain: the rings interpenetrate to 5e-7 apart), +0.19
    # (viscosity only: they stick), -0.41 (with artificial stress: they bounce back, Gray et al.)
    scene = {"name": "rings", "problem": {"name": "colliding_rings"}, "nodes": {"kind": "grid", "spacing": 0.002},
             "method": {"name": "sph", "formulation": "updated_lagrangian"},
             "effects": {"dynamics": {"cfl": 0.5}, **effects}}
    record = run_scene(scene_from_dict(scene))
    assert record["status"] == "ok", record.get("error")
    vx = np.array(record["history"]["left_ring_vx"])
    assert vx[0] == pytest.approx(0.059 * np.sqrt(1e7 / (3 * (1 - 2 * 0.3975))), rel=1e-6)
    assert (vx[-1] < -0.2 * vx[0]) if bounces else (vx[-1] > 0.1 * vx[0])


def test_bar_wave_speed_in_1d():
    # total-Lagrangian SPH on the 1D bar (E = rho = 1), end pulse; measured c = 0.9917 at dx = L/200
    # (the front's half-height arrival at L/4 and 3L/4), energy balance drift 1.9e-3
    scene = {"name": "bar", "problem": {"name": "bar_1d"}, "nodes": {"kind": "grid", "spacing": 0.005},
             "method": {"name": "sph"}, "effects": {"dynamics": {"cfl": 0.5}}}
    record = run_scene(scene_from_dict(scene))
    assert record["quantities"]["wave_speed"]["rel_error"] < 0.02
    assert record["dynamics"]["energy_drift"] < 5e-3
    scene["method"]["formulation"] = "updated_lagrangian"
    with pytest.raises(SceneError, match="method.formulation = 'updated_lagrangian' is 2D only"):
        run_scene(scene_from_dict(scene))
