"""Monaghan artificial viscosity (SPH): Pi_ab = (-alpha c mu_ab + beta mu_ab^2) / rho_ab for
approaching pairs (Monaghan 1992); a numerical device against post-shock oscillation."""

from __future__ import annotations

from ..schema import Option
from . import Effect, register_effect


@register_effect
class ArtificialViscosity(Effect):
    name = "artificial_viscosity"
    doc = "Monaghan artificial viscosity (SPH)"
    physical = False
    kinds = frozenset({"elasticity"})
    analyses = frozenset({"explicit"})
    engine_terms = frozenset({"bond"})
    params = {"alpha": Option("float", 1.0, "linear coefficient", low=0.0, low_inclusive=True),
              "beta": Option("float", 2.0, "quadratic coefficient", low=0.0, low_inclusive=True)}
