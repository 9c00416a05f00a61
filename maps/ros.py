"""ROS map_server maps: a YAML file naming an image (PGM or PNG) and how to read it."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from wheelplan.maps.errors import MapFormatError, MapTooLarge
from wheelplan.maps.files import load_yaml, quoted, read_text
from wheelplan.maps.map import MAX_CELLS, Map, check_cells


def _number(doc: dict, key: str, path: str, default=None) -> float:
    if key not in doc:
        if default is None:
            raise MapFormatError(f"{path}: no '{key}' field")
        return default
    given = doc[key]
    try:
        if isinstance(given, bool) or not isinstance(given, (int, float, str)):
            raise TypeError
        v = float(given)
    except (TypeError, ValueError):
        raise MapFormatError(f"{path}: '{key}' must be a number, got {quoted(given)}") from None
    if not math.isfinite(v):
        raise MapFormatError(f"{path}: '{key}' must be finite, got {quoted(given)}")
    return v


def read_image(path: str, max_cells: int = MAX_CELLS) -> np.ndarray:
    """(H, W) uint8 grey levels of an image file, first row = top; colour channels are averaged as map_server does."""
    if not os.path.isfile(path):
        raise MapFormatError(f"{path}: no such image file")
    try:
        with Image.open(path) as im:
            check_cells(im.height, im.width, path, max_cells)
            im.load()
            if im.mode in ("L", "P", "1", "I", "I;16"):
                a = np.asarray(im.convert("L"))
            else:
                rgb = np.asarray(im.convert("RGB"), dtype=np.float64)
                a = np.round(rgb.mean(axis=2)).astype(np.uint8)
    except Image.DecompressionBombError:
        raise MapTooLarge(f"{path}: the image claims more pixels than the limit of {max_cells} cells") from None
    except MapFormatError:
        raise
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as e:
        raise MapFormatError(f"{path}: not a readable image ({e})") from None
    return a


@dataclass(frozen=True)
class RosHeader:
    """What a map_server YAML says of its image: ``image`` (its path), ``resolution`` (m), ``origin`` (x, y) m,
    ``mode``, ``negate``, ``occupied_thresh``, ``free_thresh``."""

    image: str
    resolution: float
    origin: tuple[float, float]
    mode: str
    negate: bool
    occupied_thresh: float
    free_thresh: float


def ros_header(path: str, confined: bool = False) -> RosHeader:
    """A map_server YAML read and checked (MapFormatError naming the file and the field); its image is not read.

    ``confined`` (for files that came with an upload): the image must be named by a bare file name and be a
    regular file beside the YAML, not a link; no other path is read, whatever the YAML says.  Otherwise the
    image is read relative to the YAML's folder, as map_server does."""
    text = read_text(path)
    try:
        doc = load_yaml(text)
    except yaml.YAMLError as e:
        raise MapFormatError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise MapFormatError(f"{path}: expected a YAML mapping with image, resolution and origin")
    if "image" not in doc:
        raise MapFormatError(f"{path}: no 'image' field")
    res = _number(doc, "resolution", path)
    if res <= 0:
        raise MapFormatError(f"{path}: 'resolution' must be > 0, got {quoted(doc['resolution'])}")
    origin = doc.get("origin")
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapFormatError(f"{path}: 'origin' must be [x, y, yaw], got {quoted(origin)}")
    try:
        if any(isinstance(v, bool) or not isinstance(v, (int, float, str)) for v in origin):
            raise TypeError
        ox, oy, oyaw = (float(v) for v in origin)
    except (TypeError, ValueError):
        raise MapFormatError(f"{path}: 'origin' must be three numbers, got {quoted(origin)}") from None
    if not all(math.isfinite(v) for v in (ox, oy, oyaw)):
        raise MapFormatError(f"{path}: 'origin' must be finite, got {quoted(origin)}")
    if oyaw != 0.0:
        raise MapFormatError(f"{path}: an origin yaw of {oyaw} is not supported (only 0)")
    occ_t = _number(doc, "occupied_thresh", path, 0.65)
    free_t = _number(doc, "free_thresh", path, 0.196)
    if not (0.0 <= free_t < occ_t <= 1.0):
        raise MapFormatError(f"{path}: thresholds must satisfy 0 <= free_thresh < occupied_thresh <= 1, "
                             f"got free_thresh={free_t}, occupied_thresh={occ_t}")
    mode = doc.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise MapFormatError(f"{path}: 'mode' must be trinary, scale or raw, got {quoted(mode)}")
    negate = bool(int(_number(doc, "negate", path, 0)))
    name = doc["image"]
    if not isinstance(name, str):
        raise MapFormatError(f"{path}: 'image' must be a file name, got {quoted(name)}")
    image = os.path.join(os.path.dirname(os.path.abspath(path)), name)
    if confined:
        if name != os.path.basename(name) or name in ("", ".", "..") or os.path.isabs(name) or "\\" in name:
            raise MapFormatError(f"{os.path.basename(path)}: 'image' must name a file uploaded with the YAML, "
                                 "by its name alone (no directories)")
        if os.path.islink(image) or not os.path.isfile(image):
            raise MapFormatError(f"{os.path.basename(path)}: image {name!r} was not uploaded with it: send both "
                                 "files as form field 'file'")
    return RosHeader(image, res, (ox, oy), mode, negate, occ_t, free_t)


def load_ros(path: str, unknown: str = "blocked", max_cells: int = MAX_CELLS, confined: bool = False) -> Map:
    """A map_server YAML map (ros_header, and ``confined`` as it takes it).  ``unknown``: 'blocked' (default) or
    'free' for cells between the thresholds."""
    h = ros_header(path, confined)
    if unknown not in ("blocked", "free"):
        raise MapFormatError(f"unknown= must be 'blocked' or 'free', got {unknown!r}")
    grey = read_image(h.image, max_cells).astype(np.float64)
    if h.mode == "raw":
        occ, unk = grey >= 100 * h.occupied_thresh, grey > 100
        occ &= ~unk
    else:
        p = grey / 255.0 if h.negate else (255.0 - grey) / 255.0
        # the thresholds as ../shared/data/README states them (p >= occupied, p <= free)
        occ = p >= h.occupied_thresh
        unk = ~occ & ~(p <= h.free_thresh)
    occupied = np.flipud(occ | unk) if unknown == "blocked" else np.flipud(occ)
    return Map.from_grid(occupied, h.resolution, h.origin, np.ascontiguousarray(np.flipud(unk)), path)
