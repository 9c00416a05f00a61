"""The one error type of the maps package."""


class MapFormatError(ValueError):
    """An unreadable or invalid map file; the message names the file and what is wrong."""
