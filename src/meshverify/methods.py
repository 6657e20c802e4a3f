"""The one registry through which the runner finds every method.

A method is ``solve(ctx: RunContext) -> Solution`` plus the schema of its [method] table, the
effects it supports and its capabilities (dimensions, problem kinds, static and/or explicit
analyses), which the scene loader checks against what the problem needs before anything runs.
Methods register themselves here; the FEM reference does it through the ``meshverify.methods``
entry point (so the core never imports skfem). A third-party method does the same: a module that
calls ``register_method(Method(...))`` from a function named in its package's entry points.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import import_module
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any

from .errors import SceneError
from .schema import Option

if TYPE_CHECKING:
    from .solution import Solution

#: what a method's ``solve`` and ``free_operators`` receive: the run's ``meshverify.context.RunContext``,
#: named here without importing it (the context takes the effects' terms from the effect registry,
#: which checks methods: an import of the context here would close a circle, tests/test_layers.py)
Context = Any

__all__ = ["Method", "register_method", "get_method", "available_methods"]


@dataclass(frozen=True)
class Method:
    """A registered method.

    ``options``: schema of the keys of [method] besides ``name`` (a dict, or a function returning
    one when the schema depends on another registry, as RKPM's on the integration schemes);
    ``order(options)``: the polynomial order that selects the problem's expected rates;
    ``label(options)``: the short curve label of its runs.

    Effects, per analysis ("static", "explicit"): ``effects[analysis]`` names the effects whose
    terms its engine for that analysis implements itself (the J2 update of ``plasticity``, the wall
    of ``contact``, bond breaking of ``fracture``, ``dynamics`` itself); ``terms[analysis]`` names
    the generic terms (``meshverify.effects.GENERIC_TERMS``: ``body_force``, ``nodal_force``) the
    engine takes from the run context (``RunContext.body_force``, ``RunContext.explicit_load``),
    so every effect made only of those terms runs there without being named. A plain set for
    ``effects`` means the same set for each of ``analyses`` (the form of older third-party methods).
    ``meshverify.effects.supports(method, effect, analysis)`` is the one test of both.

    Capabilities, checked by the loader against the problem (``meshverify.loader``):
    ``kinds`` (problem kinds), ``dimensions`` (1, 2, 3), ``analyses`` ("static": a solve without
    ``effects.dynamics``; "explicit": with it), ``explicit_problems`` (None: any problem whose
    analyses include "explicit"; else only these names), ``free_body`` (solves problems without
    essential boundary conditions), ``traction`` (applies traction boundary data), and ``check``:
    a last method-specific check ``check(problem, options, effects)`` that raises SceneError
    (e.g. the Poisson ratio that bond-based peridynamics can represent).
    """

    name: str
    solve: Callable[[Context], Solution]
    options: dict[str, Option] | Callable[[], dict[str, Option]]
    effects: Mapping[str, frozenset[str]] | frozenset[str] = field(default_factory=dict)
    terms: Mapping[str, frozenset[str]] = field(default_factory=dict)
    kinds: frozenset[str] = frozenset({"poisson", "elasticity"})
    description: str = ""
    order: Callable[[dict[str, Any]], int] = field(default=lambda options: 1)
    label: Callable[[dict[str, Any]], str] | None = None
    dimensions: frozenset[int] = frozenset({2})
    analyses: frozenset[str] = frozenset({"static"})
    explicit_problems: frozenset[str] | None = None
    free_body: bool = False
    traction: bool = True
    check: Callable[[Any, dict[str, Any], dict[str, Any]], None] | None = None
    #: operators of a free body for `meshverify modes`: ctx -> {"K", "K_ref", "M", "rigid"}
    free_operators: Callable[[Context], dict[str, Any]] | None = None
    #: particle methods build their own particles (``meshverify.particles``) instead of the
    #: scene's node set, and return a ``ParticleSolution``
    particles: bool = False
    #: a reference solution (the FEM reference): reports compare the other methods with it
    reference: bool = False
    #: the size estimate (``meshverify.limits``): (options, dimension, n_nodes) -> (integration
    #: points per node, neighbours per point)
    footprint: Callable[[dict[str, Any], int, float], tuple[float, float]] = \
        field(default=lambda options, dimension, n_nodes: (1.0, 9.0))
    #: (options, explicit) -> whether the run factors its sparse matrix (the estimate counts the factors)
    direct_solve: Callable[[dict[str, Any], bool], bool] = field(default=lambda options, explicit: False)
    #: options -> the [method] keys besides the spacing that drive its memory (named in a size refusal)
    size_options: Callable[[dict[str, Any]], tuple[str, ...]] = field(default=lambda options: ())
    #: options -> the patch-table columns of a run: {"integration", "order", "cells", "variant"} (variant:
    #: the suffix of its test name, e.g. "gauss-o4", "P1")
    patch_row: Callable[[dict[str, Any]], dict[str, Any]] = field(
        default=lambda options: {"integration": None, "order": None, "cells": None, "variant": ""})

    def __post_init__(self) -> None:
        effects = self.effects
        if not isinstance(effects, Mapping):  # one set for every analysis of the method
            effects = {a: frozenset(effects) for a in self.analyses}
        object.__setattr__(self, "effects", {a: frozenset(effects.get(a, ())) for a in sorted(self.analyses)})
        object.__setattr__(self, "terms", {a: frozenset(self.terms.get(a, ())) for a in sorted(self.analyses)})

    @property
    def all_effects(self) -> frozenset[str]:
        """The effects it implements itself in any analysis (listings; support is ``effects.supports``)."""
        return frozenset().union(*self.effects.values())

    def schema(self) -> dict[str, Option]:
        """The [method] options (read at call time, so registries it depends on are current)."""
        return dict(self.options() if callable(self.options) else self.options)

    def run_label(self, options: dict[str, Any]) -> str:
        """The short label of a run with these options (curves and tables group by it)."""
        return self.label(options) if self.label is not None else self.name


_METHODS: dict[str, Method] = {}
#: modules of the methods that ship with meshverify (each registers itself on import)
_BUILTIN = ("meshverify.rk.method", "meshverify.sph.method", "meshverify.pd.method")
_loaded = False


def register_method(method: Method) -> Method:
    _METHODS[method.name] = method
    return method


def _load_entry_points() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _BUILTIN:
        try:
            import_module(module)
        except ModuleNotFoundError as exc:  # a method family still being written must not hide the others
            if exc.name is None or not module.startswith(exc.name):
                raise
    for ep in entry_points(group="meshverify.methods"):
        ep.load()()


def available_methods() -> dict[str, Method]:
    _load_entry_points()
    return dict(_METHODS)


def get_method(name: str) -> Method:
    methods = available_methods()
    if name not in methods:
        raise SceneError("method.name", name, sorted(methods), "is an unknown method")
    return methods[name]
