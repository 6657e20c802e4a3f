"""Irreversible bond breaking (peridynamics): critical stretch s0 given, or from the critical energy
release rate G0 (plane: s0 = sqrt(4 pi G0 / (9 E delta)); 3D: s0 = sqrt(5 G0 / (9 K delta)))."""

from __future__ import annotations

from ..schema import Option
from . import Effect, register_effect


@register_effect
class Fracture(Effect):
    name = "fracture"
    doc = "irreversible bond breaking (peridynamics) from a critical energy release rate G0 or stretch s0"
    kinds = frozenset({"elasticity"})
    engine_terms = frozenset({"bond"})
    params = {"G0": Option("float", None, "critical energy release rate", low=0.0),
              "s0": Option("float", None, "critical stretch", low=0.0)}
    one_of = ("G0", "s0")
