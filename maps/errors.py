"""The maps package's error types: MapFormatError, MapTooLarge for a map over a cell limit, FootprintTooLarge for
a footprint whose cell masks on a grid would be too large to make."""


class MapFormatError(ValueError):
    """An unreadable or invalid map file; the message names the file and what is wrong."""


class MapTooLarge(MapFormatError):
    """A map (or an image's header) over the cell limit it was read with: the file may be fine, the limit says no."""


class FootprintTooLarge(ValueError):
    """A footprint too large for a grid's resolution: the cell masks its exact checks need would not fit the bound
    (maps.gridcheck.MAX_MASK_ENTRIES); the message says how large a footprint the resolution allows."""

