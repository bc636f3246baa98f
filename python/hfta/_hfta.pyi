"""Type stubs of the native module ``hfta._hfta`` (re-exported by ``hfta``)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Points = npt.NDArray[np.float32]
"""An ``(n, 2)`` float32 array of x, y metres."""
Table = Dict[str, np.ndarray]
"""The ranking: equal-length arrays, best first. ``rank``, ``candidate`` (int64); ``name``,
``outcome`` (str); float32 ``energy_j``, ``path_error_ms``, ``time_s``, ``mean_slip``,
``slip_dist_m``, ``energy_per_m`` (NaN when the path is too short to say), ``cost`` (the
statistic ranked on), ``cost_mean``, ``cost_cvar90`` and ``p_fail``."""
RoverLike = Union[str, "Rover", None]
"""A preset (``"rocky8"``, ``"p3at"``), a rover TOML path, or an :class:`Rover`; None: rocky8."""

class Terrain:
    """A terrain in memory: heights, a soil class per cell, obstacles. Load it once and plan or
    rank on it as often as needed."""

    @staticmethod
    def load(
        spec: str, *, window: Optional[Tuple[float, float, float, float]] = None, soil: Optional[str] = None
    ) -> "Terrain":
        """A shipped terrain's name (``"hemisphere"``), a manifest TOML, or a DEM file (GeoTIFF,
        ESRI ASCII grid), as the CLI's TERRAIN. ``window``: cut a DEM to ``(x0, y0, x1, y1)`` in
        its own coordinates. ``soil``: every cell on this class. Raises ValueError."""
    @staticmethod
    def from_arrays(
        heights: ArrayLike,
        cell_m: float,
        *,
        soil: Union[str, ArrayLike, None] = None,
        soil_classes: Optional[Sequence[str]] = None,
        obstacles: Optional[ArrayLike] = None,
        origin: Tuple[float, float] = (0.0, 0.0),
        name: str = "arrays",
        triage: Optional[str] = None,
        soils: Optional[str] = None,
    ) -> "Terrain":
        """A terrain from a ``(ny, nx)`` heightmap (m, row 0 the southern; NaN is nodata and not
        traversable) of ``cell_m`` cells whose south-west corner is at ``origin`` (local m).
        ``soil``: one class name for every cell (default ``"roams-sand"``), or a ``(ny, nx)``
        integer array of indices into ``soil_classes``. ``obstacles``: a ``(ny, nx)`` bool array
        of cells not to drive. ``triage``: ``"limits"`` (default, the rover's, as for a DEM),
        ``"pct:20,80"`` or ``"abs:LO,HI"``. ``soils``: a soils TOML instead of the built-in."""
    @property
    def name(self) -> str: ...
    @property
    def shape(self) -> Tuple[int, int]:
        """``(ny, nx)``."""
    @property
    def cell_m(self) -> float: ...
    @property
    def extent(self) -> Tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)``, local m."""
    @property
    def soil_classes(self) -> List[str]: ...
    @property
    def paths(self) -> Dict[str, Points]:
        """The named paths the terrain ships."""
    @property
    def crs(self) -> Optional[str]:
        """The DEM's coordinate system (``EPSG:4326``...), None without GeoKeys."""
    def to_local(self, x: float, y: float) -> Tuple[float, float]:
        """A point in the DEM's own coordinates (easting, northing, or lon, lat for a
        geographic DEM) in local metres, as the CLI's ``--coords crs``."""
    def heights(self) -> npt.NDArray[np.float32]:
        """``(ny, nx)`` heights, m (NaN: nodata)."""
    def soil_index(self) -> npt.NDArray[np.uint8]:
        """``(ny, nx)`` index into :attr:`soil_classes`."""
    def obstacles(self) -> npt.NDArray[np.bool_]:
        """``(ny, nx)`` cells that are not traversable."""
    def maps(self, *, footprint_m: float = 0.4, triage: Optional[str] = None) -> Dict[str, Any]:
        """``goodness`` (``(ny, nx)`` float32 in [0, 1]), ``triage`` (``(ny, nx)`` uint8: 0 not
        traversable, 1 unknown, 2 traversable) and ``thresholds`` (lo, hi) of goodness."""

class Rover:
    """A rover with every setting a rover TOML can give."""

    @staticmethod
    def load(spec: str) -> "Rover":
        """A preset (``rocky8``, ``p3at``) or a rover TOML (``base = "..."`` and overrides)."""
    @property
    def name(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]:
        """Every setting, as plan.json's ``rover``."""

class Soil:
    """A soil class in SI units (Bekker/Wong parameters)."""

    @property
    def name(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]:
        """``n``, ``k_c`` (N/m^(n+1)), ``k_phi`` (N/m^(n+2)), ``c_pa``, ``phi_rad``,
        ``k_shear_m``, ``density_kg_m3`` and ``source``."""

def soils(path: Optional[str] = None) -> Dict[str, Soil]:
    """Every class of the built-in soil library, or of a soils TOML."""

class Plan:
    """A finished plan: what ``hfta plan`` prints and writes."""

    @property
    def ranking(self) -> Table:
        """Every candidate rolled out, best first."""
    @property
    def chosen(self) -> Dict[str, Any]:
        """plan.json's ``chosen``: ``candidate``, ``name``, ``points`` (``(n, 2)``) and
        ``predicted``; ValueError when every candidate failed in every soil sample."""
    @property
    def chosen_path(self) -> Points: ...
    @property
    def candidates(self) -> List[Points]:
        """Every candidate as rolled out, indexed by the ranking's ``candidate``."""
    @property
    def dstar(self) -> Points:
        """The D* Lite path."""
    @property
    def times(self) -> Dict[str, float]:
        """Wall time per stage, s: ``maps_s``, ``planning_s``, ``batch_s``, ``rollout_s``,
        ``rank_s``, ``total_s``."""
    @property
    def throughput(self) -> Dict[str, float]: ...
    @property
    def backend(self) -> str: ...
    @property
    def iterations(self) -> List[Dict[str, Any]]:
        """One dict per refinement iteration (plan.json's ``refinement``)."""
    @property
    def screening(self) -> Optional[Dict[str, Any]]:
        """What an anytime plan screened, at what step."""
    def to_json(self, path: Union[str, "PathLike[str]"]) -> None:
        """Write the plan file ``hfta plan --out`` writes (atomically)."""

def plan(
    terrain: Terrain,
    start: Tuple[float, float],
    goal: Tuple[float, float],
    *,
    rover: RoverLike = None,
    candidates: int = 512,
    seed: int = 1,
    iterations: int = 1,
    population: Optional[int] = None,
    elites: Optional[int] = None,
    budget: Optional[int] = None,
    time_budget: Optional[float] = None,
    step_budget: Optional[int] = None,
    soil_samples: int = 1,
    soil_seed: int = 7,
    dt: float = 0.05,
    law: str = "carrot",
    rank_by: str = "mean",
    energy_weight: float = 0.5,
    smooth: bool = True,
    footprint_m: float = 0.4,
    triage: Optional[str] = None,
    backend: str = "auto",
) -> Plan:
    """``hfta plan``: maps, D* Lite, ``candidates`` perturbed and QP-smoothed candidates, rollouts
    under ``soil_samples`` soil samples, the HFTA ranking, then ``iterations`` of cross-entropy
    refinement, or with ``time_budget`` (s) or ``step_budget`` (wheel-steps) the anytime plan.
    Every keyword is the CLI flag of the same name and default; ``law``: ``carrot`` or
    ``adaptive``; ``rank_by``: ``mean``, ``cvar`` or ``pfail``; ``backend``: ``auto``, ``cpu``
    or ``gpu``. The GIL is released while it plans. Raises ValueError."""

def rank(
    terrain: Terrain,
    paths: Union[Sequence[ArrayLike], Mapping[str, ArrayLike], ArrayLike],
    *,
    offsets: Optional[Sequence[int]] = None,
    names: Optional[Sequence[str]] = None,
    rover: RoverLike = None,
    soil_samples: int = 1,
    soil_seed: int = 7,
    dt: float = 0.05,
    law: str = "carrot",
    rank_by: str = "mean",
    energy_weight: float = 0.5,
    backend: str = "auto",
) -> Table:
    """``hfta rank``: roll the paths out under every soil sample and rank them. ``paths``: a list
    of ``(n, 2)`` arrays (named ``path0``...), a dict name -> array, or with ``offsets`` a ragged
    batch, one ``(N, 2)`` array whose path ``k`` is rows ``offsets[k]:offsets[k+1]``."""

def rollout_trace(
    terrain: Terrain,
    path: ArrayLike,
    *,
    rover: RoverLike = None,
    soil_sample: int = 0,
    soil_samples: int = 1,
    soil_seed: int = 7,
    dt: float = 0.05,
    law: str = "carrot",
) -> Dict[str, Any]:
    """One rollout of ``path`` under soil sample ``soil_sample``, per step: float32 arrays
    ``t_s``, ``x_m``, ``y_m``, ``power_w``, ``slip``, ``v_mps``, ``v_cmd_mps``,
    ``omega_cmd_rps``; ``result`` (outcome, time, energy...) and ``path`` as rolled out."""

def wheel(
    soil: Union[str, Soil],
    load_n: ArrayLike,
    slip: ArrayLike,
    *,
    rover: RoverLike = None,
    soils: Optional[str] = None,
) -> Dict[str, np.ndarray]:
    """One wheel of the rover (``hfta wheel``) on ``soil`` under loads ``load_n`` (N, 0 to 1e6)
    at slip ratios ``slip`` (-1 to 1), broadcast against each other: float32 arrays of their
    shape ``sinkage_m``, ``contact_length_m``, ``resistance_n``, ``capacity_n``, ``thrust_n``,
    ``net_thrust_n``, ``torque_nm`` and ``climb_limit_deg``."""
