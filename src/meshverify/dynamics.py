"""The one explicit integrator of meshverify: velocity Verlet with a stable step, energy
bookkeeping and a stability monitor, shared by every particle method (SPH, peridynamics).

Velocity Verlet (kick-drift-kick, second order, symplectic for conservative forces):

    v_{n+1/2} = v_n + dt/2 a_n,   u_{n+1} = u_n + dt v_{n+1/2},
    a_{n+1}   = f(u_{n+1}, v_{n+1/2}, t_{n+1}) / m,   v_{n+1} = v_{n+1/2} + dt/2 a_{n+1}.

Energy bookkeeping: kinetic K = 1/2 sum m v.v over the free (unconstrained) components, strain
energy U (from the model), external work
W_ext = int f_ext . v dt and the work of prescribed motions W_bc = int r . v dt over the
constrained components (r = -(f_int + f_ext), the reaction that keeps their acceleration zero),
both by the trapezoidal rule in displacement, 1/2 (f_n + f_n+1) . (u_n+1 - u_n). The balance
H = K + U - W_ext - W_bc stays constant for a conservative model; dissipation (artificial viscosity, damping) lowers it.

Stability monitor: a run whose balance grows by more than ``blowup`` times the largest energy seen
so far while its energy jumps by more than ``growth`` times within one check (every
``check_every`` steps), or whose state becomes non-finite, is stopped with a ``SolveError`` that says when, by how
much, and how the step compares with the stable step, so no NaNs reach a result (Belytschko,
Liu & Moran 2000, 6.2 for the energy check).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .errors import SolveError

__all__ = ["ExplicitModel", "Forces", "Constraint", "Trajectory", "integrate", "time_step"]


@dataclass
class Forces:
    """Forces on every particle for one state: internal (n, d), external (n, d) or None, and the
    strain energy U of that state (float)."""

    internal: np.ndarray
    external: np.ndarray | None = None
    strain_energy: float = 0.0


class ExplicitModel(Protocol):
    """What the integrator needs from a method: masses (n,) and the forces of a state.

    ``forces(u, v, t, dt)`` gets displacements and velocities (n, d) at time t (v at the half step)
    and the step; a model with rate equations (SPH's stress rate) advances them there.
    ``critical_dt()`` is the stable step of the model (e.g. h / c for SPH, sqrt(2 rho / sum V c / |xi|)
    for peridynamics).
    """

    mass: np.ndarray

    def forces(self, u: np.ndarray, v: np.ndarray, t: float, dt: float) -> Forces: ...

    def critical_dt(self) -> float: ...


@dataclass(frozen=True)
class Constraint:
    """Prescribed velocity on components: ``mask`` (n, d) bool, ``velocity(t)`` -> values of the
    masked entries (in the order of ``np.nonzero(mask)``) or a scalar; zero velocity clamps."""

    mask: np.ndarray
    velocity: Callable[[float], np.ndarray | float] = lambda t: 0.0


@dataclass
class Trajectory:
    """What an explicit run returns: final state, step, histories (each (n_samples,)) and frames."""

    u: np.ndarray
    v: np.ndarray
    t: float
    dt: float
    dt_critical: float
    steps: int
    history: dict[str, np.ndarray]
    frames: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    #: why a ``stop`` callback ended the run early ("" when it ran to t_end)
    stopped: str = ""

    def summary(self) -> dict[str, float | int]:
        """steps, dt, dt_critical, dt / dt_critical, t_end and energy_drift, for the result record."""
        return {"steps": self.steps, "dt": self.dt, "dt_critical": self.dt_critical,
                "dt_ratio": self.dt / self.dt_critical, "t_end": self.t, "energy_drift": self.energy_drift}

    @property
    def energy_drift(self) -> float:
        """max |H - H_0| / max(K + U): the relative error of the energy balance over the run."""
        h = self.history
        scale = float(np.max(h["kinetic"] + h["strain"])) or 1.0
        return float(np.max(np.abs(h["balance"] - h["balance"][0])) / scale)


def time_step(dt_critical: float, cfl: float, dt: float | None) -> float:
    """The step to use: ``dt`` when the scene fixes one, else ``cfl * dt_critical``."""
    if not (np.isfinite(dt_critical) and dt_critical > 0):
        raise SolveError(f"the stable time step is {dt_critical!r}: the model has no stiffness or no mass")
    return float(dt) if dt else float(cfl) * dt_critical


def refuse_unstable_step(dt: float, dt_crit: float) -> None:
    """SolveError before the first step when a fixed step exceeds the stable one (ratio > 1 + 1e-9)."""
    if not (np.isfinite(dt_crit) and dt_crit > 0):
        raise SolveError(f"the stable time step is {dt_crit!r}: the model has no stiffness or no mass")
    ratio = dt / dt_crit
    if ratio > 1.0 + 1e-9:
        raise SolveError(
            f"explicit run refused before the first step: the time step dt = {dt:.4g} is {ratio:.3g} times "
            f"the stable step {dt_crit:.4g} of this model (2 / omega_max at the initial state), where velocity "
            f"Verlet is unstable: set effects.dynamics.dt <= {dt_crit:.4g}, or remove it to step at "
            f"effects.dynamics.cfl (at most 1) x the stable step")


def integrate(
    model: ExplicitModel,
    u: np.ndarray,
    v: np.ndarray,
    dt: float,
    t_end: float,
    *,
    constraints: tuple[Constraint, ...] = (),
    probes: dict[str, Callable[[np.ndarray, np.ndarray, float], float]] | None = None,
    n_samples: int = 500,
    frames: int = 0,
    blowup: float = 0.5,
    growth: float = 100.0,
    check_every: int = 10,
    progress: bool | None = None,
    stop: Callable[[np.ndarray, np.ndarray, float], str | None] | None = None,
    adapt: float | None = None,
    refuse_unstable: bool = True,
    external: Callable[[np.ndarray, np.ndarray, float], np.ndarray] | None = None,
) -> Trajectory:
    """Advance ``model`` from (u, v) at t = 0 to ``t_end``; returns the ``Trajectory`` (final state,
    histories, frames, steps). One kick-drift-kick loop serves both step rules (``_FixedStep``,
    ``_VariableStep``): the fixed step is the variable one whose step never changes, scheduled in
    advance so that t_k = k dt exactly and samples and frames fall on step counts.

    Fixed step ``dt`` (``adapt`` None): n = ceil(t_end / dt) steps. A step above the model's
    stable step (dt > dt_crit = model.critical_dt() at the initial state) is refused before the
    first step (SolveError naming both): velocity Verlet grows the highest mode by a factor of
    order (omega dt)^2 per step there, and a short run can end before the monitor sees it (a body
    starting at rest). ``refuse_unstable=False`` lets the monitor alone handle it (its own tests).

    probes: name -> f(u, v, t) sampled with the energies at ``n_samples`` times (the tip
    displacement, the rms deviation, ...). frames: number of snapshots (u, v) kept at equal
    intervals (plus t = 0). stop: called at every check; a string ends the run early and is
    recorded as ``Trajectory.stopped``. Raises SolveError from the stability monitor.

    adapt: variable step for a model whose stable step follows its deformation (a flattening
    impact face): step k is dt_k = min(adapt * model.critical_dt(), dt, t_end - t_k), with
    critical_dt() of the state of the last ``forces`` call; kick-drift-kick with the step of each
    full step (v_n+1/2 = v_n + dt_k/2 a_n, u_n+1 = u_n + dt_k v_n+1/2, v_n+1 = v_n+1/2 + dt_k/2 a_n+1),
    samples and frames at equal times. The history then has a "dt" column; ``Trajectory.dt`` is
    the smallest step taken and ``dt_critical`` the smallest stable step seen.

    Post-drift constraint: a model with a callable ``post_drift(u, v, t)`` (a rigid wall) has it
    called after each drift; it may move u and change v (n, d) in place. Its energy goes into the
    balance as the constraint work W_c (history column "constraint_work", the negative of the
    contact loss), per step

        W_c += dK_c + dt/2 (f_int,n+1 - f_ext,n) . dv_c - 1/2 (f_int,n + f_int,n+1) . du_c,

    dK_c = 1/2 m (|v'|^2 - |v|^2) over the constraint's velocity change dv_c and du_c its position
    change: with U the trapezoidal internal work, this makes H = K + U - W_ext - W_bc - W_c exactly
    as constant as without the constraint (a node resting on the wall under a steady force gives
    W_c = 0; a node stopped from speed v gives -1/2 m v^2).

    external: the declared effects' generic loads f(u, v, t) -> (n, d) (``RunContext.explicit_load``:
    body forces, damping), added to the model's external force at every evaluation, so their
    work enters W_ext and the balance; None (no such effect) leaves the step exactly as it was.
    """
    if adapt is None:
        clock: _FixedStep | _VariableStep = _FixedStep(model, dt, t_end, n_samples, frames, refuse_unstable)
    else:
        clock = _VariableStep(dt, t_end, adapt, n_samples, frames)
    u = np.array(u, float)
    v = np.array(v, float)
    m = np.asarray(model.mass, float)[:, None]
    probes = dict(probes or {})
    prescribed = [(c.mask, c.velocity) for c in constraints]
    # kinetic energy of the free components only: a constrained layer is the driver, not the body
    # (its kinetic energy changes when its prescribed velocity jumps; that is not work on the body)
    free = np.ones(u.shape)
    for mask, _ in prescribed:
        free[mask] = 0.0

    def constrain(vel: np.ndarray, t: float) -> None:
        for mask, velocity in prescribed:
            vel[mask] = velocity(t)

    hook = _post_drift(model)
    rows: list[list[float]] = []
    kept: list[tuple[float, np.ndarray, np.ndarray]] = []
    constrain(v, 0.0)
    f = _forces(model, external, u, v, 0.0, clock.first_dt)
    clock.start(model)
    w_ext = w_bc = w_c = 0.0
    dt = 0.0

    def sample(t: float) -> None:
        kin = 0.5 * float(np.sum(m * free * v * v))
        rows.append([t, kin, f.strain_energy, w_ext, w_bc, kin + f.strain_energy - w_ext - w_bc - w_c,
                     *(float(p(u, v, t)) for p in probes.values()), *clock.row(dt),
                     *((w_c,) if hook is not None else ())])

    sample(0.0)
    if frames:
        kept.append((0.0, u.copy(), v.copy()))
    monitor = _Monitor(rows[0], blowup, growth)
    bar = clock.progress_bar(progress)
    stopped = ""
    step = 0
    t = 0.0
    a = (f.internal + (f.external if f.external is not None else 0.0)) / m
    try:
        while clock.more(step, t):
            dt, t_half, t = clock.next(step, t)
            step += 1
            v += 0.5 * dt * a
            constrain(v, t_half)
            u += dt * v
            if hook is not None:  # a post-drift constraint (a rigid wall): its energy in w_c
                u_pre, v_pre, f_pre = u.copy(), v.copy(), f
                hook(u, v, t)
            # work over the step as 1/2 (f_n + f_n+1) . du, du = dt v_n+1/2 (Belytschko, Liu & Moran 2000,
            # eq. 6.2.14): exact for constant loads and for velocities prescribed piecewise in time
            p_ext, p_bc = _powers(f, v, prescribed)  # f_n . v_n+1/2
            f = _forces(model, external, u, v, t, dt)
            q_ext, q_bc = _powers(f, v, prescribed)  # f_n+1 . v_n+1/2, before the second kick
            w_ext += 0.5 * dt * (p_ext + q_ext)
            w_bc += 0.5 * dt * (p_bc + q_bc)
            if hook is not None:
                w_c += _constraint_work(m * free, u - u_pre, v - v_pre, v_pre, f_pre, f, dt)
            a = (f.internal + (f.external if f.external is not None else 0.0)) / m
            v += 0.5 * dt * a
            constrain(v, t)
            clock.observe(model)
            last = clock.last(step, t)
            if step % check_every == 0 or last:
                monitor.check(0.5 * float(np.sum(m * free * v * v)), f.strain_energy, (w_ext, w_bc, w_c), u,
                              step, t, dt, clock.dt_crit)
                if stop is not None:
                    stopped = stop(u, v, t) or ""
            if clock.sample_due(step, t) or last or stopped:
                sample(t)
                clock.sampled(t)
            if frames and clock.frame_due(step, t, last):
                kept.append((t, u.copy(), v.copy()))
            clock.show(bar, step, t)
            if stopped:
                break
    finally:
        bar.close()
    cols = np.array(rows)
    names = ["t", "kinetic", "strain", "external_work", "boundary_work", "balance", *probes, *clock.columns,
             *(("constraint_work",) if hook is not None else ())]
    history = {name: cols[:, k] for k, name in enumerate(names)}
    clock.finish(history)
    dt_taken, dt_critical = clock.summary(step)
    return Trajectory(u=u, v=v, t=t, dt=dt_taken, dt_critical=dt_critical, steps=step, history=history,
                      frames=kept, stopped=stopped)


class _FixedStep:
    """The fixed step rule of ``integrate``: n = ceil(t_end / dt) steps, t_k = k dt (no sum of steps
    to drift), a sample every n // n_samples steps and exactly ``frames`` frames on step counts.

    The stable step is read once, before the first force evaluation, and a step above it refused
    there (``refuse_unstable_step``)."""

    columns: tuple[str, ...] = ()

    def __init__(self, model: ExplicitModel, dt: float, t_end: float, n_samples: int, frames: int,
                 refuse_unstable: bool):
        self.dt_crit = float(model.critical_dt())
        if refuse_unstable:
            refuse_unstable_step(dt, self.dt_crit)
        self.dt = dt
        self.first_dt = dt
        self.n_steps = max(1, int(math.ceil(t_end / dt - 1e-9)))
        self.sample_every = max(1, self.n_steps // max(1, n_samples))
        self.frames = frames

    def start(self, model: ExplicitModel) -> None:
        """Nothing: the stable step was read before the first force evaluation."""

    def more(self, step: int, t: float) -> bool:
        return step < self.n_steps

    def next(self, step: int, t: float) -> tuple[float, float, float]:
        """(dt, t at the half step, t at the end) of step k = ``step + 1``: t_k = k dt."""
        k = step + 1
        return self.dt, (k - 0.5) * self.dt, k * self.dt

    def observe(self, model: ExplicitModel) -> None:
        """Nothing: a fixed step does not follow the model's stable step."""

    def last(self, step: int, t: float) -> bool:
        return step == self.n_steps

    def sample_due(self, step: int, t: float) -> bool:
        return step % self.sample_every == 0

    def sampled(self, t: float) -> None:
        """Nothing: samples fall on step counts."""

    def frame_due(self, step: int, t: float, last: bool) -> bool:
        return (step * self.frames) // self.n_steps > ((step - 1) * self.frames) // self.n_steps

    def row(self, dt: float) -> tuple[float, ...]:
        return ()

    def progress_bar(self, show: bool | None):
        return _progress(self.n_steps, show)

    def show(self, bar, step: int, t: float) -> None:
        bar.update(1)

    def finish(self, history: dict[str, np.ndarray]) -> None:
        """Nothing: the history has no step column."""

    def summary(self, steps: int) -> tuple[float, float]:
        """(Trajectory.dt, Trajectory.dt_critical): the step and the stable step at the initial state."""
        return self.dt, self.dt_crit


class _VariableStep:
    """The variable step rule of ``integrate``: dt_k = min(adapt * critical_dt(), dt_max, t_end - t_k),
    the stable step re-read after every step; samples and frames at equal times, and a "dt" column
    in the history."""

    columns = ("dt",)

    def __init__(self, dt_max: float, t_end: float, adapt: float, n_samples: int, frames: int):
        if not 0.0 < adapt <= 1.0:
            raise SolveError(f"adapt = {adapt!r}: the variable step's safety factor must be in (0, 1]")
        self.dt_max, self.t_end, self.adapt = float(dt_max), t_end, adapt
        self.first_dt = self.dt_max if np.isfinite(dt_max) else 0.0
        self.sample_interval = t_end / max(1, n_samples)
        self.next_sample = self.sample_interval
        self.frames = frames
        self.next_frame = t_end / frames if frames else math.inf
        self.n_frames = 0
        self.dt_min = math.inf

    def start(self, model: ExplicitModel) -> None:
        """Read the stable step of the initial state (after the first force evaluation)."""
        self.dt_crit = float(model.critical_dt())
        self.crit_min = self.dt_crit

    def more(self, step: int, t: float) -> bool:
        return t < self.t_end * (1.0 - 1e-12)

    def next(self, step: int, t: float) -> tuple[float, float, float]:
        """(dt, t at the half step, t at the end) of the next step; SolveError when the stable step
        is no longer a positive number."""
        if not (np.isfinite(self.dt_crit) and self.dt_crit > 0):
            raise SolveError(f"explicit run stopped at step {step} (t = {t:.4g}): the stable time step became "
                             f"{self.dt_crit!r} (a point turned inside out or lost its stiffness)")
        dt = min(self.adapt * self.dt_crit, self.dt_max, self.t_end - t)
        self.dt_min = min(self.dt_min, dt)
        return dt, t + 0.5 * dt, t + dt

    def observe(self, model: ExplicitModel) -> None:
        """Re-read the stable step of the state just reached."""
        self.dt_crit = float(model.critical_dt())
        self.crit_min = min(self.crit_min, self.dt_crit)

    def last(self, step: int, t: float) -> bool:
        return t >= self.t_end * (1.0 - 1e-12)

    def sample_due(self, step: int, t: float) -> bool:
        return t >= self.next_sample * (1.0 - 1e-12)

    def sampled(self, t: float) -> None:
        while self.next_sample <= t * (1.0 + 1e-12):
            self.next_sample += self.sample_interval

    def frame_due(self, step: int, t: float, last: bool) -> bool:
        if self.n_frames >= self.frames or not (t >= self.next_frame * (1.0 - 1e-12) or last):
            return False
        self.n_frames += 1
        self.next_frame += self.t_end / self.frames
        return True

    def row(self, dt: float) -> tuple[float, ...]:
        return (dt,)

    def progress_bar(self, show: bool | None):
        return _progress(1000, show, unit="t/1000", min_total=0)

    def show(self, bar, step: int, t: float) -> None:
        bar.update(int(1000 * min(t / self.t_end, 1.0)) - bar.n)

    def finish(self, history: dict[str, np.ndarray]) -> None:
        """The step column's first entry (t = 0, before any step) takes the first step's value."""
        history["dt"][0] = history["dt"][1] if len(history["dt"]) > 1 else 0.0

    def summary(self, steps: int) -> tuple[float, float]:
        """(Trajectory.dt, Trajectory.dt_critical): the smallest step taken and the smallest stable step seen."""
        return (self.dt_min if steps else 0.0), self.crit_min


def _forces(model: ExplicitModel, external, u: np.ndarray, v: np.ndarray, t: float, dt: float) -> Forces:
    """The model's forces of a state, with the declared effects' generic loads added to its external ones."""
    f = model.forces(u, v, t, dt)
    if external is None:
        return f
    load = external(u, v, t)
    return Forces(f.internal, load if f.external is None else f.external + load, f.strain_energy)


def _post_drift(model) -> Callable[[np.ndarray, np.ndarray, float], object] | None:
    """The model's post-drift constraint (a rigid wall), or None when it has none."""
    hook = getattr(model, "post_drift", None)
    return hook if callable(hook) else None


def _constraint_work(mf: np.ndarray, du: np.ndarray, dv: np.ndarray, v_pre: np.ndarray, f_n: Forces,
                     f_1: Forces, dt: float) -> float:
    """Energy a post-drift constraint put in over one step (see ``integrate``); mf (n, d) free masses."""
    if not (du.any() or dv.any()):
        return 0.0
    v_post = v_pre + dv
    dk = 0.5 * float(np.sum(mf * (v_post * v_post - v_pre * v_pre)))
    g = f_1.internal - (f_n.external if f_n.external is not None else 0.0)
    return dk + 0.5 * dt * float(np.sum(g * dv)) - 0.5 * float(np.sum((f_n.internal + f_1.internal) * du))


class _Monitor:
    """The stability monitor of ``integrate`` (either step rule).

    A numerical blow-up is a broken balance, H - H_0 > blowup * scale (scale: the largest energy
    or work seen), together with an energy K + |U| that jumps by more than ``growth`` within one
    check (at 1.01 dt_crit Verlet's worst mode grows 277x in 10 steps), which the slow growth of a
    physical instability or of a bookkeeping error never does. For a body that starts at rest
    (no energy at the previous check) run at a step above the stable one, the jump is measured
    against the work done on it so far (external, boundary and constraint work): energy from
    nowhere."""

    def __init__(self, row0: list[float], blowup: float, growth: float):
        self.h0, self.blowup, self.growth = row0[5], blowup, growth
        self.scale = max(row0[1] + row0[2], abs(row0[5]), 1e-300)
        self.size_prev = row0[1] + abs(row0[2])

    def check(self, kin: float, strain: float, works: tuple[float, ...], u: np.ndarray, step: int, t: float,
              dt: float, dt_crit: float) -> None:
        """SolveError (with ``_diagnosis``) when the state is non-finite or the balance runs away."""
        energy = kin + strain
        balance = energy - sum(works)
        self.scale = max(self.scale, energy, *(abs(w) for w in works))
        size = kin + abs(strain)
        if self.size_prev > 0.0:
            jump = size > self.growth * self.size_prev
        else:  # from rest: only an unstable step makes energy from nowhere (a seed of a physical
            # instability grows from round-off at a stable one, and must not be stopped here)
            jump = dt > dt_crit and size > self.growth * sum(abs(w) for w in works)
        runaway = balance - self.h0 > self.blowup * self.scale and jump
        if not (np.isfinite(balance) and np.isfinite(u).all()) or runaway:
            raise SolveError(_diagnosis(step, t, self.h0, balance, self.scale, dt, dt_crit))
        self.size_prev = size


def _powers(f: Forces, v: np.ndarray, prescribed) -> tuple[float, float]:
    """External power f_ext . v and the power of the reactions on the constrained components."""
    p_ext = float(np.sum(f.external * v)) if f.external is not None else 0.0
    p_bc = 0.0
    if prescribed:
        total = f.internal + (f.external if f.external is not None else 0.0)
        for mask, _ in prescribed:
            p_bc -= float(np.sum(total[mask] * v[mask]))
    return p_ext, p_bc


def _diagnosis(step: int, t: float, h0: float, h: float, scale: float, dt: float, dt_crit: float) -> str:
    ratio = dt / dt_crit
    what = "became non-finite" if not np.isfinite(h) else \
        f"grew by {h - h0:.3e}, {(h - h0) / scale:.3g} times the largest energy of the run ({scale:.3e})"
    hint = (f"the time step dt = {dt:.4g} is {ratio:.3g} times the stable step {dt_crit:.4g}: set "
            f"effects.dynamics.cfl below 1 (or remove effects.dynamics.dt)") if ratio > 1 else \
        (f"the time step dt = {dt:.4g} is {ratio:.3g} times the stable step {dt_crit:.4g}, so the growth "
         "is physical or numerical instability of the model (e.g. SPH tensile instability), not the step")
    return (f"explicit run stopped by the stability monitor at step {step} (t = {t:.4g}): the energy "
            f"balance {what}; {hint}")


def _progress(total: int, show: bool | None, unit: str = "step", min_total: int = 2000):
    """The bar of a long run (``meshverify.feedback.progress_bar``: on a terminal from ``min_total``
    steps, anywhere with --progress); ``show`` True or False overrides. A variable-step run counts
    per mille of t_end (its number of steps is not known in advance)."""
    from .feedback import progress_bar

    if show is False:
        return progress_bar(total, "explicit run", unit=unit, quiet=True)
    return progress_bar(total, "explicit run", unit=unit, min_total=0 if show else min_total, leave=False)
