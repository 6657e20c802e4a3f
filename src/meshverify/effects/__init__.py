"""Effects a scene may declare: one module per effect, one registry, and the check of a scene's
[effects] table against its method.

"Simulate only what the scene calls for": an effect is off unless its key appears in [effects];
and its converse: a declared effect runs, or the scene is refused at load, or the run fails.
An effect is a class (``Effect``) with its parameters and the terms it contributes to a step:

- generic terms (``GENERIC_TERMS``), which an engine takes from the run context without naming
  the effect: ``body_force(params, material, x) -> (n, ncomp)``, a load per unit volume (gravity;
  static engines integrate it with their own quadrature through ``RunContext.body_force``, explicit
  ones apply b(x_I) m_I / rho at the nodes through ``RunContext.explicit_load``), and
  ``nodal_force(params, x, v, m, t) -> (n, d)``, a force on the nodes of an explicit run (damping);
- engine terms (``ENGINE_TERMS``), which an engine implements itself: ``material`` (a stress
  update: plasticity), ``constraint`` (applied after the drift: a wall), ``bond`` (a bond or pair
  modifier: fracture, SPH's artificial viscosity and stress) and ``integrator`` (dynamics).

A method supports an effect for an analysis when it names it in ``Method.effects[analysis]`` or
when every term of the effect is generic and in ``Method.terms[analysis]`` (``supports``); the
loader refuses any other declared effect with the methods that do support it, and a run whose
record lacks a declared effect fails (``run.solve``'s guard).

``physical = False`` marks a numerical device (artificial viscosity, artificial stress, damping):
it leaves the problem's physics, so its quantities are still measured in a run that declares it;
a physical effect (gravity, fracture, plasticity, contact, dynamics) changes what the problem's
exact solution and quantities describe, so only quantities that ``require`` it are measured.
``kinds`` are the problem kinds the effect means something for, ``dimensions`` the problem
dimensions and ``analyses`` the analyses ("static", "explicit") it can act in.

Adding an effect: one module here that defines the class and ends with ``@register_effect``, and
its name in ``_BUILTIN``; an effect of generic terms only then runs in every engine that applies
them, an effect with engine terms also needs its name in the ``effects`` of each method that
implements it.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any, ClassVar

from ..errors import SceneError
from ..methods import Method, available_methods
from ..schema import Option, validate_table

__all__ = ["Effect", "EFFECTS", "GENERIC_TERMS", "ENGINE_TERMS", "register_effect", "validate_effects",
           "supporting_methods", "supports"]

#: terms an engine takes from the run context without knowing the effect
GENERIC_TERMS = ("body_force", "nodal_force")
#: terms an engine implements itself (the method names the effect)
ENGINE_TERMS = ("material", "constraint", "bond", "integrator")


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
    #: problem dimensions it applies to
    dimensions: ClassVar[frozenset[int]] = frozenset({1, 2, 3})
    #: analyses it can act in ("static": a solve; "explicit": a run with effects.dynamics)
    analyses: ClassVar[frozenset[str]] = frozenset({"static", "explicit"})
    #: the engine terms it contributes (``ENGINE_TERMS``); generic ones are read from the hooks below
    engine_terms: ClassVar[frozenset[str]] = frozenset()

    #: the body-force term, or None: body_force(params, material, x (n, d)) -> (n, ncomp) per unit volume
    body_force: ClassVar[Any] = None
    #: the nodal-force term of explicit runs, or None: nodal_force(params, x (n, d), v (n, d), m (n,), t) -> (n, d)
    nodal_force: ClassVar[Any] = None

    @property
    def terms(self) -> frozenset[str]:
        """Every term it contributes: its generic hooks that are set, and its engine terms."""
        return frozenset(t for t in GENERIC_TERMS if getattr(self, t) is not None) | self.engine_terms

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


def _an(word: str) -> str:
    return ("an " if word[:1] in "aeiou" else "a ") + word


def supports(method: Method, effect: str, analysis: str) -> bool:
    """Whether ``method`` runs ``effect`` in an ``analysis`` run: it names the effect for that
    analysis, or every term of the effect is a generic one its engine applies there."""
    if effect in method.effects.get(analysis, ()):
        return True
    terms = EFFECTS[effect].terms if effect in EFFECTS else frozenset()
    return bool(terms) and terms <= method.terms.get(analysis, frozenset()) and analysis in EFFECTS[effect].analyses


def supporting_methods(effect: str, analysis: str | None = None) -> list[str]:
    """Names of the registered methods that can run ``effect`` (in an ``analysis`` run, or in any)."""
    return sorted(name for name, m in available_methods().items()
                  if any(supports(m, effect, a) for a in ((analysis,) if analysis else m.analyses)))


def validate_effects(table: dict[str, Any] | None, method: Method, kind: str | None = None,
                     analysis: str | None = None, dimension: int | None = None) -> dict[str, dict[str, Any]]:
    """Validate the [effects] table for ``method`` (and a problem of ``kind`` and ``dimension``, in
    an ``analysis`` run): known effect, valid parameters, meaningful for the kind, the dimension and
    the analysis, supported by the method for that analysis."""
    if analysis is None:
        analysis = "explicit" if "dynamics" in (table or {}) else "static"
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
        if dimension is not None and dimension not in effect.dimensions:
            raise SceneError(key, params, f"problems of dimension {', '.join(map(str, sorted(effect.dimensions)))}",
                             f"does not apply to a {dimension}D problem")
        if analysis not in effect.analyses:
            raise SceneError(key, params, f"{' or '.join(sorted(effect.analyses))} runs",
                             f"does not act in {_an(analysis)} run"
                             + (" (declare effects.dynamics for an explicit run)" if analysis == "static" else ""))
        if not supports(method, name, analysis):
            others = supporting_methods(name, analysis)
            allowed = (f"methods that support it in {analysis} runs: " + ", ".join(others)) if others else \
                f"no installed method supports it in {analysis} runs yet"
            raise SceneError(key, params, allowed, f"is not supported by method {method.name!r} in {_an(analysis)} run")
        out[name] = {k: v for k, v in values.items() if v is not None}
    return out


for _module in _BUILTIN:
    import_module(f"{__name__}.{_module}")
