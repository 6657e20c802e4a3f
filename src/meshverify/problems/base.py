"""The problem base classes under their library path: ``meshverify.problem`` holds them (and the
registry), so that methods and norms can name ``Problem`` without loading the problem library."""

from ..problem import REGISTRY, BoundaryCondition, Problem, Quantity, register_problem

__all__ = ["BoundaryCondition", "Quantity", "Problem", "REGISTRY", "register_problem"]
