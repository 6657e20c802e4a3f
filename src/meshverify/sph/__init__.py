"""Smoothed particle hydrodynamics for solids: kernel approximation and gradient operators."""

from .approx import GRADIENT_FORMS, SPHPairs, density, gradient, kernel_sum, shepard, sph_pairs

__all__ = ["GRADIENT_FORMS", "SPHPairs", "density", "gradient", "kernel_sum", "shepard", "sph_pairs"]
