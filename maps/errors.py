"""The maps package's error types: MapFormatError, and MapTooLarge for a map over a cell limit."""


class MapFormatError(ValueError):
    """An unreadable or invalid map file; the message names the file and what is wrong."""


class MapTooLarge(MapFormatError):
    """A map (or an image's header) over the cell limit it was read with: the file may be fine, the limit says no."""

