"""Monaghan (2000) artificial stress R f^n, f = W(r) / W(dp), against the tensile instability (SPH);
a numerical device."""

from __future__ import annotations

from ..schema import Option
from . import Effect, register_effect


@register_effect
class ArtificialStress(Effect):
    name = "artificial_stress"
    doc = "Monaghan (2000) artificial stress R f^n against tensile instability (SPH)"
    physical = False
    kinds = frozenset({"elasticity"})
    analyses = frozenset({"explicit"})
    engine_terms = frozenset({"bond"})
    params = {"epsilon": Option("float", 0.3, "strength epsilon", low=0.0),
              "n": Option("int", 4, "exponent n", low=0, check=None)}
