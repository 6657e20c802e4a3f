"""meshverify: meshfree solvers run next to finite-element reference solutions.

The package is organised along the data flow
scene file -> Scene -> nodes -> method (+ effects) -> Solution -> norms -> result record.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("meshverify")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
