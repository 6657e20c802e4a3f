"""The installed version of meshverify, for result records and ``--version``.

A module of its own so that modules inside the package read the version without importing the
package's ``__init__`` (which imports the API, which imports the runners: ``from . import
__version__`` in a runner closes an import circle, tests/test_layers.py).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("meshverify")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
