"""The world: map formats, footprints and collision checking."""

from maps.convert import grid_to_polygons, rasterize, rectangles
from maps.errors import MapFormatError
from maps.load import load
from maps.load import options_of as load_options
from maps.map import Map
from maps.movingai import Scenario, load_scen

__all__ = ["Map", "MapFormatError", "Scenario", "grid_to_polygons", "load", "load_options", "load_scen", "rasterize", "rectangles"]
