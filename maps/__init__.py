"""The world: map formats and occupancy grids (collision checking comes next)."""

from maps.errors import MapFormatError
from maps.grid import Map
from maps.load import load
from maps.movingai import Scenario, load_scen

__all__ = ["Map", "MapFormatError", "Scenario", "load", "load_scen"]
