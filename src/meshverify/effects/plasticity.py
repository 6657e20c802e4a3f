"""J2 plasticity with linear isotropic hardening: hypoelastic, Hughes-Winget objective rate, radial
return (the material update is ``meshverify.solid.j2``); sigma_y = yield_stress + hardening eps_p."""

from __future__ import annotations

from ..schema import Option
from . import Effect, register_effect


@register_effect
class Plasticity(Effect):
    name = "plasticity"
    doc = "J2 plasticity with linear isotropic hardening (hypoelastic, Jaumann rate, radial return)"
    kinds = frozenset({"elasticity"})
    engine_terms = frozenset({"material"})
    params = {"yield_stress": Option("float", doc="initial yield stress", low=0.0),
              "hardening": Option("float", 0.0, "linear isotropic hardening modulus", low=0.0, low_inclusive=True)}
