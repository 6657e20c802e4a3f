"""Linear elastic material in 2D (plane stress or plane strain)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Material", "von_mises"]


@dataclass(frozen=True)
class Material:
    """Isotropic linear elasticity, 2D.

    Voigt order (xx, yy, xy) with engineering shear strain gamma_xy = 2 eps_xy:
    plane stress D = E/(1-nu^2) [[1, nu, 0], [nu, 1, 0], [0, 0, (1-nu)/2]];
    plane strain D = E/((1+nu)(1-2nu)) [[1-nu, nu, 0], [nu, 1-nu, 0], [0, 0, (1-2nu)/2]].
    ``rho`` is the mass density (dynamics, gravity), ``thickness`` the out-of-plane thickness.
    """

    E: float = 1.0
    nu: float = 0.3
    plane: str = "stress"
    rho: float = 1.0
    thickness: float = 1.0

    @property
    def mu(self) -> float:
        """Shear modulus mu = E / (2 (1 + nu))."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def lam(self) -> float:
        """Effective 2D first Lame parameter: plane strain E nu/((1+nu)(1-2nu)),
        plane stress 2 lam mu/(lam + 2 mu) = E nu/(1 - nu^2)."""
        if self.plane == "strain":
            return self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        return self.E * self.nu / (1.0 - self.nu**2)

    @property
    def kappa(self) -> float:
        """Kolosov constant: 3 - 4 nu (plane strain), (3 - nu)/(1 + nu) (plane stress)."""
        return 3.0 - 4.0 * self.nu if self.plane == "strain" else (3.0 - self.nu) / (1.0 + self.nu)

    def D(self) -> np.ndarray:
        """Elasticity matrix in Voigt notation, shape (3, 3)."""
        lam, mu = self.lam, self.mu
        return np.array([[lam + 2 * mu, lam, 0.0], [lam, lam + 2 * mu, 0.0], [0.0, 0.0, mu]])

    def stress(self, grad: np.ndarray) -> np.ndarray:
        """Cauchy stress sigma = lam tr(eps) I + 2 mu eps from displacement gradients.

        grad: (n, 2, 2) with grad[:, i, j] = d u_i / d x_j. Returns (n, 2, 2).
        """
        eps = 0.5 * (grad + np.swapaxes(grad, 1, 2))
        tr = eps[:, 0, 0] + eps[:, 1, 1]
        return self.lam * tr[:, None, None] * np.eye(2)[None] + 2.0 * self.mu * eps

    def energy_density(self, grad: np.ndarray) -> np.ndarray:
        """Twice the strain energy density, eps : sigma, shape (n,)."""
        eps = 0.5 * (grad + np.swapaxes(grad, 1, 2))
        return np.einsum("nij,nij->n", eps, self.stress(grad))

    def to_dict(self) -> dict:
        return asdict(self)


def von_mises(sigma: np.ndarray) -> np.ndarray:
    """Von Mises equivalent stress q = sqrt(3/2 s : s), s = sigma - tr(sigma) I / 3.

    sigma: (n, 3, 3), or (n, 2, 2) in-plane stresses with sigma_33 = 0 (plane stress; for plane
    strain pass the full (n, 3, 3) tensor). Returns (n,). In 2D with sigma_33 = 0 this is
    sqrt(s_xx^2 - s_xx s_yy + s_yy^2 + 3 s_xy^2).
    """
    sigma = np.asarray(sigma, dtype=float)
    if sigma.shape[1:] == (2, 2):
        full = np.zeros((len(sigma), 3, 3))
        full[:, :2, :2] = sigma
        sigma = full
    tr = np.trace(sigma, axis1=1, axis2=2)
    s = sigma - (tr / 3.0)[:, None, None] * np.eye(3)[None]
    return np.sqrt(1.5 * np.einsum("nij,nij->n", s, s))
