"""The problem library: one module per problem, found by name through one registry.

>>> sorted(available())[:2]
['cooks_membrane', 'free_square']
"""

from __future__ import annotations

from typing import Any

from ..errors import SceneError
from ..material import Material
from . import poisson_sine  # noqa: F401  (each import registers its problem)
from .base import REGISTRY, BoundaryCondition, Problem, Quantity, register_problem

for _module in (
    "poisson_nonsym",
    "patch",
    "timoshenko_beam",
    "plate_with_hole",
    "cooks_membrane",
    "free_square",
    "manufactured",
    "bar_1d",
    "plate_tension",
    "plate_center_crack",
    "kalthoff_winkler",
    "oscillating_plate",
    "colliding_rings",
    "tension_block",
    "block_3d_tension",
    "taylor_bar",
):
    try:
        __import__(f"{__name__}.{_module}")
    except ModuleNotFoundError as exc:  # a module still being written must not hide the others
        if exc.name != f"{__name__}.{_module}":
            raise

__all__ = ["BoundaryCondition", "Problem", "Quantity", "available", "get_problem_class", "make_problem",
           "register_problem"]


def available() -> dict[str, type[Problem]]:
    """name -> problem class, for every registered problem."""
    return dict(REGISTRY.problems)


def get_problem_class(name: str) -> type[Problem]:
    try:
        return REGISTRY.problems[name]
    except KeyError:
        raise SceneError("problem.name", name, sorted(REGISTRY.problems), "is an unknown problem") from None


def make_problem(name: str, params: dict[str, Any] | None = None, material: Material | None = None) -> Problem:
    """Build a problem with default parameters updated by ``params`` (already validated)."""
    cls = get_problem_class(name)
    full = {k: opt.default for k, opt in cls.parameters.items()}
    full.update(params or {})
    if cls.resolve_kind(full) == "elasticity" and material is None:
        material = Material(**cls.default_material)
    return cls(full, material)
