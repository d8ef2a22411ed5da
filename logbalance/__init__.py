"""logbalance: verification and batch studies of a human balancing on a log, on Drake.

Subpackages: ``plants`` (physics), ``systems`` (controllers and closed loops),
``studies`` (specs and the batch runner), ``reports`` (statistics, figures, logs).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("logbalance")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
