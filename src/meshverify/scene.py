"""A scene under the name scripts import it from: the frozen value types (``meshverify.scene_values``)
and the functions that read and validate one (``meshverify.loader``: ``load_scene``,
``scene_from_dict``, ``read_toml``).

The loader's functions are resolved on first use, so importing the value types from here loads no
registry (the loader imports the problem, method and effect registries); the loader itself builds
the values from ``meshverify.scene_values``, so no import circle closes through this module.
"""

from __future__ import annotations

from .scene_values import FIELDS, NORMS, MethodSpec, NodeSpec, OutputSpec, ProblemSpec, Scene

__all__ = ["Scene", "ProblemSpec", "NodeSpec", "MethodSpec", "OutputSpec", "FIELDS", "NORMS"]

_LOADER = ("load_scene", "scene_from_dict", "read_toml")


def __getattr__(name: str):
    """``load_scene``, ``scene_from_dict`` and ``read_toml`` of ``meshverify.loader``, imported on first use."""
    if name in _LOADER:
        from . import loader

        return getattr(loader, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
