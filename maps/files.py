"""Reading a map's text file, with the one error a user sees when it cannot be read."""

from __future__ import annotations

from wheelplan.maps.errors import MapFormatError


def read_text(path: str) -> str:
    """The file's text (UTF-8), or MapFormatError naming the file."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError as e:
        raise MapFormatError(f"{path}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError:
        raise MapFormatError(f"{path}: not a text file") from None
