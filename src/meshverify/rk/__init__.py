"""Reproducing kernel particle method: shape functions (``shape``)."""

from .shape import RKShape, monomial_exponents, rk_shape_functions

__all__ = ["RKShape", "monomial_exponents", "rk_shape_functions"]
