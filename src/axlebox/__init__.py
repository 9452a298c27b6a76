"""axlebox: wheel-rail contact forces and rail irregularities from axle-box accelerations.

Stages (each a library of pure functions; the CLI and the batch are thin layers over them):
``axlebox.sim`` (simulated rides), ``axlebox.ingest``, ``axlebox.process``, ``axlebox.export``,
``axlebox.viz``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("axlebox")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
