"""SVG shapes as polygons: `<path d=...>` (M L H V Z C S Q T A, curves flattened), `<rect>`, `<polygon>`,
with `transform` attributes on them and their groups.

SVG's y axis points down; world coordinates are (x, -y) * scale, so a drawing
keeps its look with y up.  Bounds come from the root viewBox.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np

from wheelplan.maps.errors import MapFormatError, MapTooLarge

#: line segments per flattened curve
CURVE_STEPS = 16
_TOKEN = re.compile(r"[MmLlHhVvZzCcSsQqTtAa]|[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_ARGS = {"M": 2, "L": 2, "H": 1, "V": 1, "Z": 0, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7}


def _matrix(a, b, c, d, e, f) -> np.ndarray:
    return np.array([[a, c, e], [b, d, f], [0.0, 0.0, 1.0]])


def parse_transform(text: str, where: str) -> np.ndarray:
    """The 3x3 affine matrix of an SVG transform attribute."""
    m = np.eye(3)
    for name, args in re.findall(r"(\w+)\s*\(([^)]*)\)", text or ""):
        v = [float(x) for x in re.split(r"[\s,]+", args.strip()) if x]
        try:
            if name == "translate":
                t = _matrix(1, 0, 0, 1, v[0], v[1] if len(v) > 1 else 0.0)
            elif name == "scale":
                t = _matrix(v[0], 0, 0, v[1] if len(v) > 1 else v[0], 0, 0)
            elif name == "rotate":
                a = math.radians(v[0])
                cx, cy = (v[1], v[2]) if len(v) == 3 else (0.0, 0.0)
                t = (_matrix(1, 0, 0, 1, cx, cy) @ _matrix(math.cos(a), math.sin(a), -math.sin(a), math.cos(a), 0, 0)
                     @ _matrix(1, 0, 0, 1, -cx, -cy))
            elif name == "matrix":
                t = _matrix(*v[:6])
            elif name == "skewX":
                t = _matrix(1, 0, math.tan(math.radians(v[0])), 1, 0, 0)
            elif name == "skewY":
                t = _matrix(1, math.tan(math.radians(v[0])), 0, 1, 0, 0)
            else:
                raise MapFormatError(f"{where}: unknown transform {name!r}")
        except (IndexError, TypeError):
            raise MapFormatError(f"{where}: bad arguments to {name}({args})") from None
        m = m @ t
    return m


def _arc_points(p0, rx, ry, phi, large, sweep, p1):
    # SVG endpoint parameterisation -> centre parameterisation (SVG 1.1, appendix F.6)
    if rx == 0 or ry == 0 or np.allclose(p0, p1):
        return [p1]
    rx, ry = abs(rx), abs(ry)
    c, s = math.cos(phi), math.sin(phi)
    dx, dy = (p0[0] - p1[0]) / 2, (p0[1] - p1[1]) / 2
    x1, y1 = c * dx + s * dy, -s * dx + c * dy
    lam = x1 * x1 / (rx * rx) + y1 * y1 / (ry * ry)
    if lam > 1:
        rx, ry = rx * math.sqrt(lam), ry * math.sqrt(lam)
    num = rx * rx * ry * ry - rx * rx * y1 * y1 - ry * ry * x1 * x1
    den = rx * rx * y1 * y1 + ry * ry * x1 * x1
    k = math.sqrt(max(0.0, num / den)) * (-1 if large == sweep else 1)
    cx1, cy1 = k * rx * y1 / ry, -k * ry * x1 / rx
    cx = c * cx1 - s * cy1 + (p0[0] + p1[0]) / 2
    cy = s * cx1 + c * cy1 + (p0[1] + p1[1]) / 2
    t0 = math.atan2((y1 - cy1) / ry, (x1 - cx1) / rx)
    t1 = math.atan2((-y1 - cy1) / ry, (-x1 - cx1) / rx)
    dt = t1 - t0
    if sweep and dt < 0:
        dt += 2 * math.pi
    elif not sweep and dt > 0:
        dt -= 2 * math.pi
    ts = t0 + dt * np.arange(1, CURVE_STEPS + 1) / CURVE_STEPS
    return [(cx + c * rx * math.cos(t) - s * ry * math.sin(t), cy + s * rx * math.cos(t) + c * ry * math.sin(t)) for t in ts]


def parse_path(d: str, where: str, max_vertices: int | None = None) -> list[np.ndarray]:
    """The subpaths of a path's ``d`` as (K, 2) arrays of points (user units), curves flattened; MapTooLarge
    when its data gives more than ``max_vertices`` points (stopped as the count passes it)."""
    tokens = _TOKEN.findall(d or "")
    limit = math.inf if max_vertices is None else max_vertices
    rings: list[list] = []
    cur: list = []
    pos = np.zeros(2)
    start = np.zeros(2)
    last_ctrl = None
    cmd = None
    prev = ""
    i = 0

    def num():
        nonlocal i
        if i >= len(tokens) or tokens[i].isalpha():
            raise MapFormatError(f"{where}: path data ends or a command comes where a number was expected")
        i += 1
        return float(tokens[i - 1])

    def flush():
        nonlocal cur, made
        if len(cur) >= 3:
            rings.append(np.array(cur))
            made += len(cur)
        cur = []

    made = 0  # the points of the rings made so far
    while i < len(tokens):
        if made + len(cur) > limit:  # counted as they are made (a curve makes CURVE_STEPS of them)
            raise MapTooLarge(f"{where}: its path data has more than the limit of {limit} vertices")
        if tokens[i].isalpha():
            cmd = tokens[i]
            i += 1
        elif cmd is None:
            raise MapFormatError(f"{where}: path data must start with a command, got {tokens[i]!r}")
        up, rel = cmd.upper(), cmd.islower()
        base = pos if rel else np.zeros(2)
        if up == "Z":
            flush()
            pos = start.copy()
            last_ctrl = None
            continue
        args = [num() for _ in range(_ARGS[up])]
        ctrl = None
        if up == "M":
            flush()
            pos = base + args
            start = pos.copy()
            cur = [tuple(pos)]
            cmd = "l" if rel else "L"  # further pairs are line-tos
        elif up == "L":
            pos = base + args
            cur.append(tuple(pos))
        elif up == "H":
            pos = np.array([(pos[0] if rel else 0.0) + args[0], pos[1]])
            cur.append(tuple(pos))
        elif up == "V":
            pos = np.array([pos[0], (pos[1] if rel else 0.0) + args[0]])
            cur.append(tuple(pos))
        elif up in "CSQT":
            if up == "C":
                c1, c2, end = base + args[0:2], base + args[2:4], base + args[4:6]
            elif up == "S":
                c1 = 2 * pos - last_ctrl if last_ctrl is not None and prev in "CS" else pos
                c2, end = base + args[0:2], base + args[2:4]
            elif up == "Q":
                c1, end = base + args[0:2], base + args[2:4]
                c2 = None
            else:
                c1 = 2 * pos - last_ctrl if last_ctrl is not None and prev in "QT" else pos
                end, c2 = base + args[0:2], None
            t = np.arange(1, CURVE_STEPS + 1)[:, None] / CURVE_STEPS
            if c2 is None:
                pts = (1 - t) ** 2 * pos + 2 * (1 - t) * t * c1 + t ** 2 * end
                ctrl = c1
            else:
                pts = (1 - t) ** 3 * pos + 3 * (1 - t) ** 2 * t * c1 + 3 * (1 - t) * t ** 2 * c2 + t ** 3 * end
                ctrl = c2
            cur.extend(map(tuple, pts))
            pos = end
        elif up == "A":
            end = base + args[5:7]
            cur.extend(_arc_points(pos, args[0], args[1], math.radians(args[2]), bool(args[3]), bool(args[4]), end))
            pos = end
        prev = up
        last_ctrl = ctrl
    flush()
    return rings


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def svg_shapes(path: str, max_vertices: int | None = None) -> tuple[list[np.ndarray], tuple[float, float, float, float] | None]:
    """The closed rings of every path, rect and polygon (user units, transforms applied) and the viewBox;
    MapTooLarge past ``max_vertices`` points in all (curves flattened)."""
    try:
        root = ET.parse(path).getroot()
    except OSError as e:
        raise MapFormatError(f"{path}: cannot read ({e.strerror})") from None
    except ET.ParseError as e:
        raise MapFormatError(f"{path}: not valid XML ({e})") from None
    if _local(root.tag) != "svg":
        raise MapFormatError(f"{path}: the root element is <{_local(root.tag)}>, not <svg>")
    view = None
    if root.get("viewBox"):
        try:
            vx, vy, vw, vh = (float(v) for v in re.split(r"[\s,]+", root.get("viewBox").strip()))
            view = (vx, vy, vx + vw, vy + vh)
        except ValueError:
            raise MapFormatError(f"{path}: bad viewBox {root.get('viewBox')!r}") from None
    shapes: list[np.ndarray] = []
    count = [0]

    def walk(el, m):
        m = m @ parse_transform(el.get("transform", ""), f"{path}: <{_local(el.tag)} id={el.get('id')!r}>")
        tag = _local(el.tag)
        where = f"{path}: <{tag} id={el.get('id')!r}>"
        if tag in ("defs", "metadata", "namedview", "clipPath", "mask", "symbol"):
            return
        rings = []
        if tag == "path":
            rings = parse_path(el.get("d", ""), where, max_vertices)
        elif tag == "rect":
            x, y = float(el.get("x", 0)), float(el.get("y", 0))
            w, h = float(el.get("width", 0)), float(el.get("height", 0))
            rings = [np.array([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])] if w > 0 and h > 0 else []
        elif tag == "polygon":
            v = [float(t) for t in re.split(r"[\s,]+", el.get("points", "").strip()) if t]
            rings = [np.array(v).reshape(-1, 2)] if len(v) >= 6 else []
        for r in rings:
            h = np.column_stack([r, np.ones(len(r))]) @ m.T
            shapes.append(h[:, :2])
            count[0] += len(r)
        if max_vertices is not None and count[0] > max_vertices:
            raise MapTooLarge(f"{where}: the shapes so far have {count[0]} vertices, over the limit of {max_vertices}")
        for child in el:
            walk(child, m)

    walk(root, np.eye(3))
    return shapes, view
