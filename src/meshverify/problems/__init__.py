"""The problem library: one module per problem, each registered on import (the base classes and the
registry's look-ups are ``meshverify.problem``, re-exported here).

>>> sorted(available())[:2]
['cooks_membrane', 'free_square']
"""

from __future__ import annotations

from ..problem import BoundaryCondition, Problem, Quantity, available, get_problem_class, make_problem, register_problem
from . import poisson_sine  # noqa: F401  (each import registers its problem)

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
