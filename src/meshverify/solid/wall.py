"""A rigid plane wall as a kinematic constraint, for any explicit method (FEM, RKPM, SPH).

The wall is the plane {x : (x - p) . n = 0}; the body lives on the side (x - p) . n >= 0 (n is the
unit normal pointing into the body side). After each drift of the velocity-Verlet step
(``meshverify.dynamics.integrate`` calls ``post_drift``), for every node with signed distance
d = (x - p) . n < 0 (behind the wall) -- and, with ``lift_off = False``, every node that has ever
touched it:

    x <- x - d n                         (put on the wall)
    v_n = v . n;  v <- v - min(v_n, 0) n (remove the normal velocity into the wall; held nodes:
                                          v <- v - v_n n, they stay on the wall)

Frictionless by default. Coulomb friction (``friction = mu > 0``): the tangential velocity of a
node the wall acted on is reduced by at most mu |dv_n| (the friction impulse is bounded by mu times
the normal impulse of the step), and its position by dt times that change -- the kinematic
(impulse) form of Coulomb's law; it stops a sliding node, never reverses it.

This is the kinematic (velocity/position) constraint of explicit impact codes (the "rigid wall"
of DYNA, Hallquist 2006, sec. 23), not a penalty: no stiffness enters the stable step, the wall
takes no time step of its own, and the kinetic energy it removes (each node that hits the wall
loses 1/2 m v_n^2) is booked by the integrator as the constraint work W_c, so the energy balance
closes (the contact loss is -W_c). The wall records the normal impulse it applied
(``impulse``, sum of m dv_n, force x time, per unit of whatever the masses are per) and the first
and last times it acted, from which the mean wall force over a contact is impulse / duration.

Arrays: positions x, velocities v (n, 2); masses m (n,).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import SceneError

__all__ = ["RigidWall"]


class RigidWall:
    """Rigid plane wall through ``point`` with unit ``normal`` into the body side (both (2,)).

    ``lift_off``: nodes may leave the wall (False: once touched they stay on it, free to slide);
    ``friction``: Coulomb coefficient mu >= 0 (kinematic impulse form, see the module docstring).
    Call ``enforce(x, v, m, dt, t)`` after each drift (in place), or let a model call it from its
    ``post_drift``. State: ``touched`` (n,) bool, ``impulse`` (normal impulse so far), ``t_first``,
    ``t_last`` (first and last time the wall acted, nan before); the kinetic energy it removes is
    the integrator's constraint work W_c.
    """

    def __init__(self, point: Sequence[float], normal: Sequence[float], lift_off: bool = True,
                 friction: float = 0.0):
        p = np.asarray(point, float).reshape(-1)
        nrm = np.asarray(normal, float).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise SceneError("effects.contact.point", list(point), "a list of two finite numbers")
        length = float(np.hypot(*nrm)) if nrm.shape == (2,) else 0.0
        if not (length > 0 and math.isfinite(length)):
            raise SceneError("effects.contact.normal", list(normal), "a non-zero list of two numbers")
        if not (isinstance(friction, int | float) and friction >= 0 and math.isfinite(friction)):
            raise SceneError("effects.contact.friction", friction, "a finite number >= 0")
        self.point = p
        self.normal = nrm / length
        self.lift_off = bool(lift_off)
        self.friction = float(friction)
        self.touched: np.ndarray | None = None
        self.impulse = 0.0
        self.t_first = math.nan
        self.t_last = math.nan

    @classmethod
    def from_params(cls, params: dict) -> RigidWall:
        """From a validated ``effects.contact`` table (point, normal, lift_off, friction)."""
        return cls(params.get("point", [0.0, 0.0]), params.get("normal", [0.0, 1.0]),
                   params.get("lift_off", True), params.get("friction", 0.0))

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance (x - p) . n, (n,) for x (n, 2); negative behind the wall."""
        return (x[:, 0] - self.point[0]) * self.normal[0] + (x[:, 1] - self.point[1]) * self.normal[1]

    def enforce(self, x: np.ndarray, v: np.ndarray, m: np.ndarray, dt: float, t: float) -> np.ndarray:
        """Apply the constraint in place to positions x and velocities v (n, 2); masses m (n,).
        Returns the indices of the nodes it acted on."""
        if self.touched is None or len(self.touched) != len(x):
            self.touched = np.zeros(len(x), bool)
        d = self.distance(x)
        behind = d < 0.0
        act = behind | self.touched if not self.lift_off else behind
        idx = np.flatnonzero(act)
        if not len(idx):
            return idx
        nx, ny = self.normal
        dpen = np.minimum(d[idx], 0.0) if self.lift_off else d[idx]  # held nodes are pulled back too
        x[idx, 0] -= dpen * nx
        x[idx, 1] -= dpen * ny
        vn = v[idx, 0] * nx + v[idx, 1] * ny
        dvn = -np.minimum(vn, 0.0) if self.lift_off else -vn
        # nodes that are behind the wall but moving out keep their velocity (dvn = 0)
        v[idx, 0] += dvn * nx
        v[idx, 1] += dvn * ny
        if self.friction > 0.0:
            vt0, vt1 = v[idx, 0] - (v[idx, 0] * nx + v[idx, 1] * ny) * nx, \
                v[idx, 1] - (v[idx, 0] * nx + v[idx, 1] * ny) * ny
            speed = np.hypot(vt0, vt1)
            cut = np.minimum(speed, self.friction * np.abs(dvn))
            scale = np.where(speed > 0, cut / np.where(speed > 0, speed, 1.0), 0.0)
            v[idx, 0] -= scale * vt0
            v[idx, 1] -= scale * vt1
            x[idx, 0] -= dt * scale * vt0
            x[idx, 1] -= dt * scale * vt1
        self.impulse += float(np.sum(m[idx] * dvn))
        if (dvn != 0).any() or (dpen != 0).any():
            if math.isnan(self.t_first):
                self.t_first = t
            self.t_last = t
        self.touched[idx] = True
        return idx
