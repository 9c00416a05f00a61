"""The world: map formats, footprints and collision checking."""

from wheelplan.maps.convert import grid_to_polygons, rasterize, rectangles
from wheelplan.maps.errors import FootprintTooLarge, MapFormatError, MapTooLarge
from wheelplan.maps.load import load
from wheelplan.maps.load import options_of as load_options
from wheelplan.maps.map import Map
from wheelplan.maps.movingai import Scenario, load_scen

__all__ = ["FootprintTooLarge", "Map", "MapFormatError", "MapTooLarge", "Scenario", "grid_to_polygons", "load", "load_options", "load_scen", "rasterize", "rectangles"]
