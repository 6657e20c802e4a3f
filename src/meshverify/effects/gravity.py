"""Gravity: the body force b = rho g per unit volume (elasticity, 2D), a generic term: every engine
that applies body forces runs it (static: integrated with the engine's quadrature; explicit:
b m_I / rho = m_I g at the nodes, so a free body falls 1/2 g t^2)."""

from __future__ import annotations

import numpy as np

from ..schema import Option
from . import Effect, register_effect


def _rho_g(params: dict, material, x: np.ndarray) -> np.ndarray:
    """b(x) = rho g, shape (n, 2)."""
    return np.broadcast_to(material.rho * np.asarray(params["g"], float), (len(x), 2)).copy()


@register_effect
class Gravity(Effect):
    name = "gravity"
    doc = "body force rho * g"
    kinds = frozenset({"elasticity"})
    dimensions = frozenset({2})
    params = {"g": Option("list[float]", [0.0, -9.81], "gravitational acceleration (gx, gy)",
                          check=lambda v: None if len(v) == 2 else "a list of two numbers [gx, gy]")}
    body_force = staticmethod(_rho_g)
