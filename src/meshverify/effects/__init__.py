"""Effects a scene may declare: one module per effect, one registry, and the check of a scene's
[effects] table against its method.

"Simulate only what the scene calls for": an effect is off unless its key appears in [effects].
An effect is a class (``Effect``) with its parameters and the terms a step may ask it for:

- ``body_force(params, material, x) -> (n, ncomp)``: a load per unit volume (gravity), summed by
  ``RunContext.body_force`` over the declared effects, each timed under its own name;
- anything else a method's step needs from it (a stress update, a constraint, extra forces),
  reached through ``RunContext.effect(name)``, which times the work and records that it ran.

``physical = False`` marks a numerical device (artificial viscosity, artificial stress, damping):
it leaves the problem's physics, so its quantities are still measured in a run that declares it;
a physical effect (gravity, fracture, plasticity, contact, dynamics) changes what the problem's
exact solution and quantities describe, so only quantities that ``require`` it are measured.
``kinds`` are the problem kinds the effect means something for. Which method supports which
effect is declared by the methods themselves (``Method.effects``).

Adding an effect: one module here that defines the class and ends with ``register_effect(...)``,
its name in ``_BUILTIN``, and the name in the ``effects`` of each method that supports it.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any, ClassVar

import numpy as np

from ..errors import SceneError
from ..methods import Method, available_methods
from ..schema import Option, validate_table

__all__ = ["Effect", "EFFECTS", "register_effect", "validate_effects", "supporting_methods"]


class Effect:
    """Base class of an effect; subclasses set the class attributes and the terms they provide."""

    name: ClassVar[str]
    doc: ClassVar[str]
    params: ClassVar[dict[str, Option]] = {}
    #: at most one of these keys may be given, and (if non-empty) exactly one must be
    one_of: ClassVar[tuple[str, ...]] = ()
    #: changes the physics (False: a numerical device the quantities tolerate)
    physical: ClassVar[bool] = True
    #: problem kinds it applies to
    kinds: ClassVar[frozenset[str]] = frozenset({"poisson", "elasticity"})

    #: the body-force term, or None: body_force(params, material, x (n, 2)) -> (n, ncomp)
    body_force: ClassVar[Any] = None

    def __repr__(self) -> str:
        return f"<effect {self.name}>"


#: name -> effect (an instance of its class)
EFFECTS: dict[str, Effect] = {}
_BUILTIN = ("dynamics", "fracture", "plasticity", "contact", "gravity", "damping", "artificial_viscosity",
            "artificial_stress")


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Class decorator: make the effect available to scenes under ``cls.name``."""
    EFFECTS[cls.name] = cls()
    return cls


def supporting_methods(effect: str) -> list[str]:
    """Names of the registered methods that can run ``effect``."""
    return sorted(name for name, m in available_methods().items() if effect in m.effects)


def validate_effects(table: dict[str, Any] | None, method: Method,
                     kind: str | None = None) -> dict[str, dict[str, Any]]:
    """Validate the [effects] table for ``method`` (and a problem of ``kind``): known effect, valid
    parameters, meaningful for the kind, supported by the method."""
    out: dict[str, dict[str, Any]] = {}
    for name, params in (table or {}).items():
        key = f"effects.{name}"
        if name not in EFFECTS:
            raise SceneError(key, params, sorted(EFFECTS), "is an unknown effect")
        effect = EFFECTS[name]
        if params is True:  # `gravity = true` means: with default parameters
            params = {}
        if not isinstance(params, dict):
            raise SceneError(key, params, "a table of its parameters, true (defaults) or false (off)", "is not a table")
        values = validate_table(params, effect.params, key + ".")
        if effect.one_of:
            given = [k for k in effect.one_of if values.get(k) is not None]
            if len(given) != 1:
                raise SceneError(key, params, f"exactly one of {', '.join(effect.one_of)}",
                                 "needs exactly one of its alternative keys")
        if kind is not None and kind not in effect.kinds:
            raise SceneError(key, params, f"problems of kind {', '.join(sorted(effect.kinds))}",
                             f"does not apply to a {kind} problem")
        if name not in method.effects:
            others = supporting_methods(name)
            allowed = ("methods that support it: " + ", ".join(others)) if others else \
                "no installed method supports it yet"
            raise SceneError(key, params, allowed, f"is not supported by method {method.name!r}")
        out[name] = {k: v for k, v in values.items() if v is not None}
    return out


def body_force_of(effects: dict[str, dict[str, Any]], material, x: np.ndarray) -> dict[str, np.ndarray]:
    """The body-force terms of the declared effects at points x: name -> (n, ncomp)."""
    return {name: EFFECTS[name].body_force(params, material, x) for name, params in effects.items()
            if EFFECTS[name].body_force is not None}


for _module in _BUILTIN:
    import_module(f"{__name__}.{_module}")
