"""A rigid plane wall: the plane through ``point`` with unit ``normal`` pointing to the body's side;
a kinematic constraint (``meshverify.solid.wall``) keeps the body on that side and reports the
energy it removes."""

from __future__ import annotations

from ..schema import Option
from . import Effect, register_effect


@register_effect
class Contact(Effect):
    name = "contact"
    doc = "frictionless (or Coulomb) rigid wall: the plane through `point` with outward `normal`"
    kinds = frozenset({"elasticity"})
    engine_terms = frozenset({"constraint"})
    params = {
        "point": Option("list[float]", [0.0, 0.0], "a point of the wall plane",
                        check=lambda v: None if len(v) == 2 else "a list of two numbers"),
        "normal": Option("list[float]", [0.0, 1.0], "the wall's normal, pointing into the body side",
                         check=lambda v: None if len(v) == 2 and (v[0] ** 2 + v[1] ** 2) > 0 else
                         "a non-zero list of two numbers"),
        "lift_off": Option("bool", True, "nodes may leave the wall (false: held on it once in contact)"),
        "friction": Option("float", 0.0, "Coulomb friction coefficient", low=0.0, low_inclusive=True),
    }
