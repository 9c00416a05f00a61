"""maps.load: one entry point that picks the reader from the file's extension."""

from __future__ import annotations

import inspect
import os

from wheelplan.maps.errors import MapFormatError
from wheelplan.maps.image import load_image
from wheelplan.maps.map import Map
from wheelplan.maps.movingai import load_movingai
from wheelplan.maps.polygons import load_geojson, load_svg, load_wkt
from wheelplan.maps.ros import load_ros

READERS = {
    ".yaml": load_ros, ".yml": load_ros,
    ".map": load_movingai,
    ".geojson": load_geojson, ".json": load_geojson,
    ".wkt": load_wkt,
    ".svg": load_svg,
    ".png": load_image, ".pgm": load_image, ".jpg": load_image, ".jpeg": load_image, ".bmp": load_image,
}


def options_of(path: str) -> list[str]:
    """The keyword options the reader of ``path`` takes."""
    reader = READERS.get(os.path.splitext(path)[1].lower())
    return [] if reader is None else [p for p in inspect.signature(reader).parameters if p != "path"]


def load(path, keepout=None, confined: bool = False, **options) -> Map:
    """Read a map file, choosing the format by extension.

    ROS map_server ``.yaml`` (unknown='blocked'|'free', max_cells); MovingAI
    ``.map`` (cell_size m, max_cells); ``.geojson``/``.json``, ``.wkt``, ``.svg``
    polygons (scale, bounds); plain images ``.png``/``.pgm``/``.jpg`` (resolution
    m/pixel, threshold, origin, max_cells).  An option the format does not take
    is an error, so a typo is not silently ignored.  ``keepout``: a keepout mask's
    file (a grid; maps.zones), whose keepout cells become obstacles; it is read
    with the map's ``max_cells`` where its format takes them.  ``confined`` (an
    upload's files): a file the map names (a ROS YAML's image) must lie beside it,
    for the map and the mask alike; formats that read no other file ignore it.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    reader = READERS.get(ext)
    if reader is None:
        if not os.path.exists(path):
            raise MapFormatError(f"{path}: no such file")
        raise MapFormatError(f"{path}: unknown map format {ext or '(no extension)'!r}; "
                             f"expected one of {', '.join(sorted(READERS))}")
    if not os.path.isfile(path):
        raise MapFormatError(f"{path}: no such file")
    allowed = options_of(path)
    extra = sorted(set(options) - set(allowed))
    if extra:
        raise MapFormatError(f"{path}: option(s) {', '.join(extra)} do not apply to {ext} maps "
                             f"(they take {', '.join(allowed) or 'none'})")
    m = reader(path, **options, **({"confined": True} if confined and "confined" in allowed else {}))
    if keepout is None:
        return m
    from wheelplan.maps.zones import with_keepout

    shared = {k: v for k, v in options.items() if k == "max_cells" and k in options_of(keepout)}
    return with_keepout(m, load(keepout, confined=confined, **shared))
