"""hfta from Python: load terrains, plan and rank rover paths, trace rollouts and evaluate the
wheel-soil model, with NumPy arrays in and out.

Every computation is the Rust library's (the same code as the ``hfta`` command line, so a plan
here is bit for bit the CLI's); the native module ``hfta._hfta`` only converts. Errors are
``ValueError`` with the CLI's message. The GIL is released while terrains load, maps compute and
rollouts run.

Arrays of a grid are ``(ny, nx)`` with row 0 the southern (lowest y) row, as matplotlib's
``origin="lower"`` draws them; flip a north-up raster (rasterio, GDAL) with ``numpy.flipud``.
Points are ``(n, 2)`` arrays of x, y metres in the terrain's local frame.
"""

from ._hfta import (
    Plan,
    Rover,
    Soil,
    Terrain,
    __version__,
    plan,
    rank,
    rollout_trace,
    soils,
    wheel,
)

__all__ = [
    "Plan",
    "Rover",
    "Soil",
    "Terrain",
    "__version__",
    "plan",
    "rank",
    "rollout_trace",
    "soils",
    "wheel",
]
