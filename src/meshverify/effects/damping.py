"""Mass-proportional viscous damping, f_I = -c m_I v_I (a numerical device: a quasi-static state
reached by an explicit run, e.g. a body settling under its own weight). A generic nodal-force term
of explicit runs, so every explicit engine that applies nodal forces runs it; with velocity Verlet
the velocity is the half-step one, and the dissipated energy enters the balance as external work."""

from __future__ import annotations

import numpy as np

from ..schema import Option
from . import Effect, register_effect


def _viscous(params: dict, x: np.ndarray, v: np.ndarray, m: np.ndarray, t: float) -> np.ndarray:
    """f = -c m v, shape of v (n, d)."""
    return -float(params["coefficient"]) * np.asarray(m, float)[:, None] * v


@register_effect
class Damping(Effect):
    name = "damping"
    doc = "mass-proportional viscous damping f = -c m v (explicit runs)"
    physical = False
    kinds = frozenset({"elasticity"})
    analyses = frozenset({"explicit"})
    params = {"coefficient": Option("float", doc="damping coefficient c (1/s)", low=0.0, low_inclusive=True)}
    nodal_force = staticmethod(_viscous)
