"""meshverify: meshfree solvers run next to finite-element reference solutions.

The package is organised along the data flow
scene file -> Scene -> nodes -> method (+ effects) -> Solution -> norms -> result record.

The Python API (``meshverify.api``), e.g.::

    import meshverify as mv
    result = mv.run(mv.load_scene("scenes/rkpm/poisson_sine.toml"))
    print(result.status, result.errors["energy"])
"""

import sys
import types

from .version import __version__

_API = ("Result", "load_scene", "scene_from_dict", "run", "study", "patch", "modes")
__all__ = ["__version__", *_API]


class _Package(types.ModuleType):
    """The API names win over the submodules of the same name (``meshverify.run``, ``.patch``,
    ``.modes``): importing a submodule sets it as an attribute of the package, which would
    otherwise replace ``mv.run`` the function by ``meshverify.run`` the module. ``from
    meshverify.run import run_scene`` is unaffected (it reads sys.modules). The API is imported on
    first use, so ``import meshverify`` stays cheap (no numba, no sympy)."""

    def __getattribute__(self, name: str):
        if name in _API:
            from . import api

            return getattr(api, name)
        return super().__getattribute__(name)


sys.modules[__name__].__class__ = _Package
