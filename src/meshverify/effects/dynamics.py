"""Explicit time integration: the shared velocity-Verlet integrator (``meshverify.dynamics``) to
``t_end`` with a stable step ``cfl * dt_critical`` (or a fixed ``dt``)."""

from __future__ import annotations

from ..schema import Option
from . import Effect, register_effect


@register_effect
class Dynamics(Effect):
    name = "dynamics"
    doc = "explicit time integration (velocity Verlet) to t_end with a stable time step"
    kinds = frozenset({"elasticity"})
    analyses = frozenset({"explicit"})
    engine_terms = frozenset({"integrator"})
    params = {
        "t_end": Option("float", None, "end time (default: the problem's own, e.g. one period)", low=0.0),
        "cfl": Option("float", 0.5, "safety factor on the critical time step", low=0.0, high=1.0, high_inclusive=True),
        "dt": Option("float", None, "fixed time step (overrides cfl)", low=0.0),
    }
