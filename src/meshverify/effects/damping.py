"""Mass-proportional viscous damping: f = -c m v (a numerical device for quasi-static runs)."""

from __future__ import annotations

from ..schema import Option
from . import Effect, register_effect


@register_effect
class Damping(Effect):
    name = "damping"
    doc = "mass-proportional viscous damping"
    physical = False
    kinds = frozenset({"elasticity"})
    params = {"coefficient": Option("float", doc="damping coefficient (1/s)", low=0.0, low_inclusive=True)}
