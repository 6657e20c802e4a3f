"""What a method receives for one run: scene, problem, nodes, effects, and the phase timer."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .nodes import NodeSet
    from .problem import Problem
    from .scene_values import Scene

__all__ = ["PHASES", "RunContext"]

#: phases every result reports (seconds; 0.0 where a method has no such phase)
PHASES = ("nodes", "neighbors", "shape", "assemble", "solve", "post")


@dataclass
class RunContext:
    """One run. Methods time their work with ``with ctx.phase("assemble"):`` and wrap the work of
    each declared effect in ``with ctx.effect("gravity") as params:``; an effect that the scene did
    not declare is never entered, and the result lists exactly the effects that ran.
    """

    scene: Scene
    problem: Problem
    nodes: NodeSet | None
    timings: dict[str, float] = field(default_factory=lambda: dict.fromkeys(PHASES, 0.0))
    effects_ran: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    #: the linear solver that ran (static implicit methods set it: "cholmod", "superlu", "amg", ...)
    linear_solver: str | None = None

    @property
    def options(self) -> dict[str, Any]:
        """The validated [method] table (without ``name``)."""
        return dict(self.scene.method.options)

    @property
    def declared_effects(self) -> dict[str, dict[str, Any]]:
        return {k: dict(v) for k, v in self.scene.effects.items()}

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        from .feedback import log

        t0 = time.perf_counter()
        label = getattr(self.scene, "name", "run")
        log.debug("%s: %s ...", label, name)
        try:
            yield
        finally:
            seconds = time.perf_counter() - t0
            self.timings[name] = self.timings.get(name, 0.0) + seconds
            log.info("%s: %-9s %9.3f s", label, name, seconds)

    def body_force(self, x: np.ndarray) -> np.ndarray | None:
        """Sum of the body-force terms of the declared effects at points x (n, 2), (n, ncomp); None
        when no declared effect has one. Each term is timed under its effect's name."""
        from .effects import EFFECTS

        total = None
        for name in self.scene.effects:
            if EFFECTS[name].body_force is None:
                continue
            with self.effect(name) as params:
                b = EFFECTS[name].body_force(params, self.problem.material, x)
            total = b if total is None else total + b
        return total

    def explicit_load(self, reference: np.ndarray, mass: np.ndarray):
        """The declared effects' generic terms for an explicit engine, as f_ext(u, v, t) -> (n, d)
        for ``dynamics.integrate(..., external=...)``, or None when no declared effect has one.

        At the nodal points x = X + u (``reference`` X (n, d), u the engine's nodal unknowns):
        body forces b(x) per unit volume act on the lumped volume m_I / rho (``mass`` m (n,), rho
        the problem's density), so a body-force-only load b = rho g accelerates every node by g
        exactly; nodal forces f(x, v, m, t) as they are. Each term is timed under its effect's name.
        """
        from .effects import EFFECTS

        names = [n for n in self.scene.effects
                 if EFFECTS[n].body_force is not None or EFFECTS[n].nodal_force is not None]
        if not names:
            return None
        X = np.asarray(reference, float)
        m = np.asarray(mass, float)
        rho = float(getattr(self.problem.material, "rho", 1.0) or 1.0)
        volume = (m / rho)[:, None]

        def load(u: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
            x = X + u
            total = np.zeros_like(u)
            for name in names:
                effect = EFFECTS[name]
                with self.effect(name) as params:
                    if effect.body_force is not None:
                        total += volume * effect.body_force(params, self.problem.material, x)
                    if effect.nodal_force is not None:
                        total += effect.nodal_force(params, x, v, m, t)
            return total

        return load

    @contextmanager
    def effect(self, name: str) -> Iterator[dict[str, Any]]:
        if name not in self.scene.effects:
            raise RuntimeError(f"effect {name!r} was not declared by the scene")  # a method bug
        t0 = time.perf_counter()
        try:
            yield dict(self.scene.effects[name])
        finally:
            self.effects_ran[name] = self.effects_ran.get(name, 0.0) + time.perf_counter() - t0
