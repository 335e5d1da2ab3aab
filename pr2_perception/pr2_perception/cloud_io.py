"""Cloud files: PCD (as PCL writes them), PLY, and .npz (``xyz``, ``rgb`` arrays).

PCD: header lines (VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT,
VIEWPOINT, POINTS, DATA) then the points, ``ascii`` or ``binary``
(little-endian, packed rows). Fields x y z are required; a colour may come
as ``rgb`` (float32 whose bits are 0x00RRGGBB; in ASCII files modern PCL
writes those bits as an unsigned integer, older PCL as a float, both are
read), ``rgba`` (uint32 0xAARRGGBB) or separate ``r``, ``g``, ``b`` fields;
other fields are ignored. ``binary_compressed`` files are read through
Open3D's reader.

PLY: ``ascii``, ``binary_little_endian`` or ``binary_big_endian``; the ``vertex`` element's x y z
and, if present, ``red green blue`` (or ``r g b``); other elements are skipped.

Points with a NaN coordinate (an organised cloud's pixels without depth) are
dropped. A file without colour reads as ``rgb`` None (``read_cloud`` makes it
grey); recognition needs colour, so callers should say so.
"""
from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from .cloud import DEFAULT_GREY, Cloud

_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4",
              ("U", 8): "u8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8"}
_HEADER_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
                "POINTS", "DATA")


class CloudFileError(ValueError):
    """A cloud file that cannot be read: the message names the file and the problem."""


def _parse_header(raw: bytes, path) -> tuple[dict, int]:
    header: dict[str, list[str]] = {}
    position = 0
    while True:
        end = raw.find(b"\n", position)
        if end < 0:
            raise CloudFileError(f"{path}: PCD header has no DATA line")
        line = raw[position:end].decode("ascii", errors="replace").strip()
        position = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        key = key.upper()
        if key not in _HEADER_KEYS:
            raise CloudFileError(f"{path}: unknown PCD header line {line!r}")
        header[key] = values
        if key == "DATA":
            return header, position


def _int_entry(header, key, path, default=None) -> int:
    if key not in header:
        if default is not None:
            return default
        raise CloudFileError(f"{path}: PCD header lacks {key}")
    try:
        (value,) = header[key]
        value = int(value)
    except ValueError:
        raise CloudFileError(f"{path}: PCD {key} must be one integer, got {header[key]}") from None
    if value < 0:
        raise CloudFileError(f"{path}: PCD {key} must be >= 0, got {value}")
    return value


def read_pcd_arrays(path):
    """``(xyz (N, 3) float32, rgb (N, 3) uint8 or None)`` of a PCD file (NaN points dropped)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"cloud file not found: {path}")
    raw = path.read_bytes()
    header, data_start = _parse_header(raw, path)
    fields = header.get("FIELDS")
    if not fields:
        raise CloudFileError(f"{path}: PCD header lacks FIELDS")
    sizes = header.get("SIZE", [])
    types = header.get("TYPE", [])
    counts = header.get("COUNT", ["1"] * len(fields))
    if not (len(sizes) == len(types) == len(counts) == len(fields)):
        raise CloudFileError(
            f"{path}: PCD FIELDS ({len(fields)}), SIZE ({len(sizes)}), TYPE ({len(types)}) and "
            f"COUNT ({len(counts)}) must have the same number of entries"
        )
    duplicated = sorted({name for name in fields if fields.count(name) > 1})
    if duplicated:
        raise CloudFileError(f"{path}: PCD field {duplicated[0]!r} appears more than once in FIELDS "
                             f"{' '.join(fields)}")
    missing = [a for a in "xyz" if a not in fields]
    if missing:
        raise CloudFileError(f"{path}: PCD has no field(s) {missing}; it has {fields}")
    width = _int_entry(header, "WIDTH", path)
    height = _int_entry(header, "HEIGHT", path, default=1)
    points = _int_entry(header, "POINTS", path, default=width * height)
    if points != width * height:
        raise CloudFileError(f"{path}: PCD POINTS {points} != WIDTH * HEIGHT {width * height}")
    formats = []
    for name, size, kind, count in zip(fields, sizes, types, counts):
        try:
            fmt = _PCD_TYPES[(kind.upper(), int(size))]
            count = int(count)
        except (KeyError, ValueError):
            raise CloudFileError(
                f"{path}: PCD field {name!r} has unsupported TYPE {kind} SIZE {size} COUNT {count}"
            ) from None
        formats.append((fmt, count))
    mode = header["DATA"][0].lower() if header["DATA"] else ""
    if mode == "binary":
        columns, packed = _read_binary(raw[data_start:], fields, formats, points, path)
    elif mode == "ascii":
        columns, packed = _read_ascii(raw[data_start:], fields, formats, points, path)
    elif mode == "binary_compressed":
        return _read_with_open3d(path)
    else:
        raise CloudFileError(f"{path}: PCD DATA must be ascii, binary or binary_compressed, "
                             f"got {header['DATA']}")
    return _finite_points(columns, packed, path)


def _finite_points(columns: dict, packed, path):
    """``(xyz, rgb or None)`` from named columns (and a packed 0x..RRGGBB colour), NaN points dropped."""
    xyz = np.stack([np.asarray(columns[a], np.float32) for a in "xyz"], axis=1)
    rgb = None
    if packed is not None:
        rgb = np.empty((len(packed), 3), np.uint8)
        rgb[:, 0] = (packed >> 16) & 0xFF
        rgb[:, 1] = (packed >> 8) & 0xFF
        rgb[:, 2] = packed & 0xFF
    else:
        channels = next((names for names in (("r", "g", "b"), ("red", "green", "blue"))
                         if all(name in columns for name in names)), None)
        if channels is not None:
            rgb = np.stack([_channel(columns[name]) for name in channels], axis=1)
    finite = np.isfinite(xyz)
    valid = finite[:, 0] & finite[:, 1] & finite[:, 2]
    if not valid.all():
        xyz = xyz[valid]
        rgb = None if rgb is None else rgb[valid]
    return xyz, rgb


def _channel(values) -> np.ndarray:
    """One colour channel as uint8: integers as they are, floats in [0, 1] scaled to 0..255."""
    values = np.asarray(values)
    if np.issubdtype(values.dtype, np.floating):
        finite = values[np.isfinite(values)]
        if len(finite) and finite.max() <= 1.0:
            values = values * 255.0
        values = np.rint(np.nan_to_num(values))
    return np.clip(values, 0, 255).astype(np.uint8)


def _colour_field(fields):
    return next((f for f in ("rgb", "rgba") if f in fields), None)


def _read_binary(data: bytes, fields, formats, points, path):
    dtype = np.dtype([(name, "<" + fmt, (count,)) if count > 1 else (name, "<" + fmt)
                      for name, (fmt, count) in zip(fields, formats)])
    expected = points * dtype.itemsize
    if len(data) < expected:
        raise CloudFileError(
            f"{path}: binary PCD data has {len(data)} bytes, expected POINTS * point size = "
            f"{points} * {dtype.itemsize} = {expected}"
        )
    table = np.frombuffer(data, dtype, count=points)
    colour = _colour_field(fields)
    packed = None
    if colour is not None:
        column = table[colour]
        if column.dtype.itemsize != 4:
            raise CloudFileError(f"{path}: PCD colour field {colour!r} must be 4 bytes")
        packed = np.ascontiguousarray(column).view(np.uint32)
    return {name: table[name] for name in fields if table[name].ndim == 1}, packed


def _read_ascii(data: bytes, fields, formats, points, path):
    columns, position = {}, 0
    for name, (_, count) in zip(fields, formats):
        columns[name] = position
        position += count
    text = data.decode("ascii", errors="replace")
    try:
        table = np.loadtxt(io.StringIO(text), dtype=np.float64, ndmin=2) if text.strip() \
            else np.zeros((0, position))
    except ValueError as error:
        raise CloudFileError(f"{path}: ASCII PCD data is not numeric: {error}") from None
    if table.shape != (points, position):
        raise CloudFileError(
            f"{path}: ASCII PCD data has {table.shape[0]} rows of {table.shape[1]} values, "
            f"expected POINTS {points} rows of {position}"
        )
    colour = _colour_field(fields)
    packed = None
    if colour is not None and points:
        values = table[:, columns[colour]]
        first_line = text.lstrip().split("\n", 1)[0].split()
        token = first_line[columns[colour]]
        if re.fullmatch(r"\d+", token):
            # Modern PCL: the colour's bits as an unsigned integer.
            packed = values.astype(np.uint32)
        else:
            # Older PCL: the float whose bits are the colour.
            packed = values.astype(np.float32).view(np.uint32)
    elif colour is not None:
        packed = np.zeros(0, np.uint32)
    named = {name: table[:, column] for name, column in columns.items()}
    for name, (fmt, _) in zip(fields, formats):
        if fmt[0] in "ui":  # integer fields (r, g, b as U 1) keep an integer type
            named[name] = named[name].astype(np.int64)
    return named, packed


def _read_with_open3d(path):
    import open3d as o3d

    cloud = o3d.io.read_point_cloud(str(path), format="pcd", remove_nan_points=True)
    xyz = np.asarray(cloud.points, np.float32)
    if len(xyz) == 0:
        raise CloudFileError(f"{path}: Open3D read no points from this binary_compressed PCD")
    rgb = (np.rint(np.asarray(cloud.colors) * 255).astype(np.uint8)
           if cloud.has_colors() else None)
    return xyz, rgb


def write_pcd(path, cloud: Cloud, *, binary: bool = True, colour_field: str = "rgb") -> None:
    """Write ``cloud`` as PCL does: fields x y z rgb (float bits) or rgba (uint32)."""
    if colour_field not in ("rgb", "rgba"):
        raise ValueError(f"colour_field must be 'rgb' or 'rgba', got {colour_field!r}")
    n = len(cloud)
    packed = ((cloud.rgb[:, 0].astype(np.uint32) << 16) | (cloud.rgb[:, 1].astype(np.uint32) << 8)
              | cloud.rgb[:, 2].astype(np.uint32))
    if colour_field == "rgba":
        packed |= np.uint32(0xFF000000)
    kind = "F" if colour_field == "rgb" else "U"
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\n"
        "VERSION 0.7\n"
        f"FIELDS x y z {colour_field}\nSIZE 4 4 4 4\nTYPE F F F {kind}\nCOUNT 1 1 1 1\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n"
        f"DATA {'binary' if binary else 'ascii'}\n"
    )
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        if binary:
            block = np.empty((n, 4), "<f4")
            block[:, :3] = cloud.xyz
            block[:, 3].view("<u4")[:] = packed
            out.write(block.tobytes())
        else:
            table = np.empty(n, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("c", "u4")])
            for axis in "xyz":
                table[axis] = cloud.xyz[:, "xyz".index(axis)]
            table["c"] = packed
            # '%.9g' round-trips float32 exactly; the colour as an integer (modern PCL).
            np.savetxt(out, table, fmt="%.9g %.9g %.9g %u")


def write_npz(path, cloud: Cloud) -> None:
    np.savez(path, xyz=cloud.xyz, rgb=cloud.rgb)


def read_npz_arrays(path):
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"cloud file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            if "xyz" not in archive.files:
                raise CloudFileError(f"{path}: .npz has no 'xyz' array (it has {archive.files})")
            xyz = archive["xyz"]
            rgb = archive["rgb"] if "rgb" in archive.files else None
    except (OSError, ValueError) as error:
        if isinstance(error, CloudFileError):
            raise
        raise CloudFileError(f"{path}: not a readable .npz archive: {error}") from None
    if xyz.ndim != 2 or xyz.shape[1] != 3 or not np.issubdtype(xyz.dtype, np.number):
        raise CloudFileError(f"{path}: 'xyz' must be a numeric (N, 3) array, got {xyz.shape} "
                             f"{xyz.dtype}")
    if rgb is not None and (rgb.shape != xyz.shape or not np.issubdtype(rgb.dtype, np.integer)):
        raise CloudFileError(f"{path}: 'rgb' must be an integer array of shape {xyz.shape}, got "
                             f"{rgb.shape} {rgb.dtype}")
    if rgb is not None and (rgb.min(initial=0) < 0 or rgb.max(initial=0) > 255):
        raise CloudFileError(f"{path}: 'rgb' values must lie in 0..255")
    xyz = xyz.astype(np.float32)
    finite = np.isfinite(xyz)
    valid = finite[:, 0] & finite[:, 1] & finite[:, 2]
    rgb = None if rgb is None else rgb.astype(np.uint8)
    if not valid.all():
        xyz, rgb = xyz[valid], (None if rgb is None else rgb[valid])
    return xyz, rgb


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}


_PLY_BYTE_ORDERS = {"binary_little_endian": "<", "binary_big_endian": ">"}


def _ply_header(raw: bytes, path):
    """``(format, [(element, count, [(property, dtype) or None for a list])], data start)``."""
    if not raw.startswith(b"ply"):
        raise CloudFileError(f"{path}: not a PLY file (it does not start with 'ply')")
    end = raw.find(b"end_header")
    if end < 0:
        raise CloudFileError(f"{path}: PLY header has no end_header line")
    start = raw.find(b"\n", end) + 1
    fmt, elements = None, []
    for line in raw[:end].decode("ascii", errors="replace").splitlines()[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1] if len(words) > 1 else ""
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if words[1] == "list":
                elements[-1][2].append((words[-1], None))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
            else:
                raise CloudFileError(f"{path}: unsupported PLY property line {line!r}")
        else:
            raise CloudFileError(f"{path}: unexpected PLY header line {line!r}")
    if fmt not in ("ascii", *_PLY_BYTE_ORDERS):
        raise CloudFileError(f"{path}: PLY format must be ascii, binary_little_endian or "
                             f"binary_big_endian, got {fmt!r}")
    return fmt, elements, start


def read_ply_arrays(path):
    """``(xyz (N, 3) float32, rgb (N, 3) uint8 or None)`` of a PLY file's vertices (NaN dropped)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"cloud file not found: {path}")
    raw = path.read_bytes()
    fmt, elements, start = _ply_header(raw, path)
    names = [name for name, _, _ in elements]
    if "vertex" not in names:
        raise CloudFileError(f"{path}: PLY has no vertex element (it has {names})")
    _, count, properties = elements[names.index("vertex")]
    fields = [name for name, _ in properties]
    duplicated = sorted({name for name in fields if fields.count(name) > 1})
    if duplicated:
        raise CloudFileError(f"{path}: PLY vertex property {duplicated[0]!r} appears more than once")
    missing = [a for a in "xyz" if a not in fields]
    if missing:
        raise CloudFileError(f"{path}: PLY vertices have no propert(ies) {missing}; they have {fields}")
    before = elements[:names.index("vertex")]
    if any(kind is None for _, n, props in before if n for _, kind in props) or \
            any(kind is None for _, kind in properties):
        raise CloudFileError(f"{path}: PLY list properties are supported only after the vertices")
    if fmt in _PLY_BYTE_ORDERS:
        order = _PLY_BYTE_ORDERS[fmt]
        dtype = np.dtype([(name, order + kind) for name, kind in properties])
        offset = start + sum(n * np.dtype([(q, order + k) for q, k in props]).itemsize
                             for _, n, props in before)
        if len(raw) < offset + count * dtype.itemsize:
            raise CloudFileError(f"{path}: binary PLY data is shorter than its {count} vertices of "
                                 f"{dtype.itemsize} bytes")
        table = np.frombuffer(raw, dtype, count=count, offset=offset)
        columns = {name: table[name] for name in fields}
    else:
        text = raw[start:].decode("ascii", errors="replace")
        skip = sum(n for _, n, _ in before)
        try:
            table = np.loadtxt(io.StringIO(text), dtype=np.float64, ndmin=2, skiprows=skip,
                               max_rows=count) if count else np.zeros((0, len(fields)))
        except ValueError as error:
            raise CloudFileError(f"{path}: ASCII PLY vertices are not numeric: {error}") from None
        if table.shape != (count, len(fields)):
            raise CloudFileError(f"{path}: ASCII PLY has {table.shape[0]} vertex rows of "
                                 f"{table.shape[1]} values, expected {count} of {len(fields)}")
        columns = {name: (table[:, i].astype(np.int64) if kind[0] in "ui" else table[:, i])
                   for i, (name, kind) in enumerate(properties)}
    return _finite_points(columns, None, path)


def write_ply(path, cloud: Cloud, *, binary: bool = True) -> None:
    """Write ``cloud`` as PLY vertices: float x y z, uchar red green blue."""
    n = len(cloud)
    header = ("ply\n" f"format {'binary_little_endian' if binary else 'ascii'} 1.0\n"
              f"element vertex {n}\n" "property float x\nproperty float y\nproperty float z\n"
              "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n")
    table = np.empty(n, [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"),
                         ("blue", "u1")])
    for i, axis in enumerate("xyz"):
        table[axis] = cloud.xyz[:, i]
    for i, channel in enumerate(("red", "green", "blue")):
        table[channel] = cloud.rgb[:, i]
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        if binary:
            out.write(table.tobytes())
        else:
            np.savetxt(out, table, fmt="%.9g %.9g %.9g %u %u %u")


_READERS = {".pcd": read_pcd_arrays, ".ply": read_ply_arrays, ".npz": read_npz_arrays}


def read_cloud_arrays(path):
    """``(xyz, rgb or None)`` of a ``.pcd``, ``.ply`` or ``.npz`` file; rgb None: no colour."""
    suffix = Path(path).suffix.lower()
    if suffix not in _READERS:
        raise ValueError(f"unsupported cloud file type {suffix!r} for {path}; use .pcd, .ply or .npz")
    return _READERS[suffix](path)


def _to_cloud(xyz, rgb, default_rgb) -> Cloud:
    if rgb is None:
        rgb = np.empty(xyz.shape, np.uint8)
        rgb[:] = np.asarray(default_rgb, np.uint8)
    return Cloud(xyz, rgb)


def read_cloud(path, *, default_rgb=DEFAULT_GREY) -> Cloud:
    """Read a ``.pcd``, ``.ply`` or ``.npz`` cloud; colourless files get ``default_rgb``."""
    return _to_cloud(*read_cloud_arrays(path), default_rgb)


def write_cloud(path, cloud: Cloud, **options) -> None:
    """Write a ``.pcd`` (options: ``binary``, ``colour_field``), ``.ply`` (``binary``) or ``.npz``."""
    suffix = Path(path).suffix.lower()
    if suffix == ".pcd":
        write_pcd(path, cloud, **options)
    elif suffix == ".ply":
        write_ply(path, cloud, **options)
    elif suffix == ".npz":
        write_npz(path, cloud)
    else:
        raise ValueError(f"unsupported cloud file type {suffix!r} for {path}; use .pcd, .ply or .npz")
