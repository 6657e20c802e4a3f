"""Integration schemes of the RKPM weak form, found by name through one registry.

A scheme is one module that ends with one registration line::

    register_scheme(Scheme("dni", build=lambda domain, nodes, shape_fn, opts: dni_rule(domain, nodes, shape_fn),
                           description="direct nodal integration at the nodes"))

``build(domain, nodes, shape_fn, opts) -> IntegrationRule`` gives the operators at the scheme's
points (``integration.rule``); ``options`` are the scheme's own [method] keys (Gauss: order,
cells, offset), merged into RKPM's schema; ``patch_variants`` are the option sets that
``meshverify patch`` tests (Gauss: each order on aligned and misaligned cells); ``label(opts)``
the suffix of the run label (``rkpm-gauss-o4``). Everything else (RKPM's ``integration`` choices,
``meshverify patch``, ``meshverify bench``, the CLI defaults, ``meshverify methods``, studies
and tests) reads ``SCHEMES``, so a new scheme appears everywhere without other edits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import import_module
from typing import Any

from ..errors import SceneError
from ..schema import Option

__all__ = ["Scheme", "SCHEMES", "register_scheme", "get_scheme", "schemes"]


@dataclass(frozen=True)
class Scheme:
    name: str
    build: Callable[..., Any]
    description: str
    options: dict[str, Option] = field(default_factory=dict)
    patch_variants: tuple[dict[str, Any], ...] = ({},)
    label: Callable[[dict[str, Any]], str] | None = None


SCHEMES: dict[str, Scheme] = {}
#: the schemes that ship with meshverify; each module registers itself on import
_BUILTIN = ("gauss", "dni", "scni", "mscni")


def register_scheme(scheme: Scheme) -> Scheme:
    """Make ``scheme`` available as ``[method] integration = scheme.name`` (idempotent)."""
    SCHEMES[scheme.name] = scheme
    return scheme


def schemes() -> dict[str, Scheme]:
    """name -> Scheme, builtin ones first, then any registered later, in registration order."""
    for module in _BUILTIN:
        import_module(f"{__name__}.{module}")
    return dict(SCHEMES)


def get_scheme(name: str) -> Scheme:
    known = schemes()
    if name not in known:
        raise SceneError("method.integration", name, sorted(known), "is an unknown integration scheme")
    return known[name]
