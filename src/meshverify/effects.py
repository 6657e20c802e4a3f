"""Effects a scene may declare, and the check of a scene's [effects] table against its method.

"Simulate only what the scene calls for": an effect is off unless its key appears in [effects];
a method adds the code of an effect to its step only when it is declared (through
``RunContext.effect``), and the result lists the effects that ran and what each cost. Which
method supports which effect is declared by the methods themselves (``Method.effects``), so this
table never goes out of date.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .errors import SceneError
from .methods import Method, available_methods
from .schema import Option, validate_table

__all__ = ["Effect", "EFFECTS", "validate_effects", "supporting_methods"]


@dataclass(frozen=True)
class Effect:
    name: str
    doc: str
    params: dict[str, Option]
    #: at most one of these keys may be given, and (if non-empty) exactly one must be
    one_of: tuple[str, ...] = ()


EFFECTS: dict[str, Effect] = {
    e.name: e
    for e in [
        Effect(
            "dynamics",
            "explicit time integration (velocity Verlet) to t_end with a stable time step",
            {
                "t_end": Option("float", None, "end time (default: the problem's own, e.g. one period)", low=0.0),
                "cfl": Option("float", 0.5, "safety factor on the critical time step", low=0.0,
                              high=1.0, high_inclusive=True),
                "dt": Option("float", None, "fixed time step (overrides cfl)", low=0.0),
            },
        ),
        Effect(
            "fracture",
            "irreversible bond breaking (peridynamics) from a critical energy release rate G0 or stretch s0",
            {"G0": Option("float", None, "critical energy release rate", low=0.0),
             "s0": Option("float", None, "critical stretch", low=0.0)},
            one_of=("G0", "s0"),
        ),
        Effect(
            "plasticity",
            "J2 plasticity with linear isotropic hardening (hypoelastic, Jaumann rate, radial return)",
            {"yield_stress": Option("float", doc="initial yield stress", low=0.0),
             "hardening": Option("float", 0.0, "linear isotropic hardening modulus", low=0.0, low_inclusive=True)},
        ),
        Effect(
            "contact",
            "frictionless (or Coulomb) rigid wall: the plane through `point` with outward `normal`",
            {"point": Option("list[float]", [0.0, 0.0], "a point of the wall plane",
                             check=lambda v: None if len(v) == 2 else "a list of two numbers"),
             "normal": Option("list[float]", [0.0, 1.0], "the wall's normal, pointing into the body side",
                              check=lambda v: None if len(v) == 2 and (v[0] ** 2 + v[1] ** 2) > 0 else
                              "a non-zero list of two numbers"),
             "lift_off": Option("bool", True, "nodes may leave the wall (false: held on it once in contact)"),
             "friction": Option("float", 0.0, "Coulomb friction coefficient", low=0.0, low_inclusive=True)},
        ),
        Effect(
            "gravity",
            "body force rho * g",
            {"g": Option("list[float]", [0.0, -9.81], "gravitational acceleration (gx, gy)",
                         check=lambda v: None if len(v) == 2 else "a list of two numbers [gx, gy]")},
        ),
        Effect(
            "damping",
            "mass-proportional viscous damping",
            {"coefficient": Option("float", doc="damping coefficient (1/s)", low=0.0, low_inclusive=True)},
        ),
        Effect(
            "artificial_viscosity",
            "Monaghan artificial viscosity (SPH)",
            {"alpha": Option("float", 1.0, "linear coefficient", low=0.0, low_inclusive=True),
             "beta": Option("float", 2.0, "quadratic coefficient", low=0.0, low_inclusive=True)},
        ),
        Effect(
            "artificial_stress",
            "Monaghan (2000) artificial stress R f^n against tensile instability (SPH)",
            {"epsilon": Option("float", 0.3, "strength epsilon", low=0.0),
             "n": Option("int", 4, "exponent n", low=0, check=None)},
        ),
    ]
}


def supporting_methods(effect: str) -> list[str]:
    """Names of the registered methods that can run ``effect``."""
    return sorted(name for name, m in available_methods().items() if effect in m.effects)


def validate_effects(table: dict[str, Any] | None, method: Method) -> dict[str, dict[str, Any]]:
    """Validate the [effects] table for ``method``: known effect, valid parameters, supported."""
    out: dict[str, dict[str, Any]] = {}
    for name, params in (table or {}).items():
        key = f"effects.{name}"
        if name not in EFFECTS:
            raise SceneError(key, params, sorted(EFFECTS), "is an unknown effect")
        effect = EFFECTS[name]
        if params is True:  # `gravity = true` means: with default parameters
            params = {}
        values = validate_table(params, effect.params, key + ".")
        if effect.one_of:
            given = [k for k in effect.one_of if values.get(k) is not None]
            if len(given) != 1:
                raise SceneError(key, params, f"exactly one of {', '.join(effect.one_of)}",
                                 "needs exactly one of its alternative keys")
        if name not in method.effects:
            others = supporting_methods(name)
            allowed = ("methods that support it: " + ", ".join(others)) if others else \
                "no installed method supports it yet"
            raise SceneError(key, params, allowed, f"is not supported by method {method.name!r}")
        out[name] = {k: v for k, v in values.items() if v is not None}
    return out
