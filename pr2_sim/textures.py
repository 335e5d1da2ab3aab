"""Label-like textures painted from an object's colour shares.

Each object.yaml lists its texture's colours with the share of texels each covers and a
pattern (band, stripes, text, disc, blocks, border, speckle; the first "background"
colour gets what is left). Every pattern is a priority map over the texels: a colour takes
exactly ``round(share * texels)`` still-unpainted texels, lowest priority first, so the
shapes look like print (a stripe, a line of words, a logo disc) while the colour shares
come out exactly as listed. The result is deterministic (seeded from the object's name).

    python -m pr2_sim.textures            # (re)paint every object in the package's models/objects
    python -m pr2_sim.textures DIR        # ... in another catalogue folder (never implicitly:
                                          # $PR2_SIM_OBJECTS_DIR folders are the user's files)
"""
from __future__ import annotations

import sys
import zlib
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.ndimage import gaussian_filter

from . import data_dirs
from .objects import Colour, ObjectModel, load_object

TEXTURE_SIZE = 256
PRINT_NOISE = 3  # +- grey levels of texel noise, so surfaces are not perfectly flat


def _priority(pattern: str, size: int, rng: np.random.Generator) -> np.ndarray:
    """Priority per texel (lower = painted first) for one pattern."""
    y, x = np.mgrid[0:size, 0:size].astype(float)
    if pattern == "band":
        centre = rng.uniform(0.25, 0.75) * size
        return np.abs(y - centre) + x / (10 * size)
    if pattern == "stripes":
        period = size / rng.integers(4, 9)
        slant = rng.choice([0.0, 0.5, -0.5])
        return np.mod(x + slant * y, period) + y / (10 * size)
    if pattern == "disc":
        cx, cy = rng.uniform(0.3, 0.7, size=2) * size
        return np.hypot(x - cx, y - cy)
    if pattern == "border":
        return np.minimum.reduce([x, y, size - 1 - x, size - 1 - y]) + rng.random((size, size)) * 0.1
    if pattern == "blocks":
        cell = size // 16
        order = rng.permutation(16 * 16).reshape(16, 16)
        cells = order[(y // cell).astype(int), (x // cell).astype(int)]
        return cells * size * 4.0 + np.hypot(np.mod(x, cell) - cell / 2, np.mod(y, cell) - cell / 2)
    if pattern == "text":
        return _text_priority(size, rng)
    if pattern == "speckle":
        return gaussian_filter(rng.random((size, size)), sigma=3, mode="wrap")
    raise ValueError(f"unknown texture pattern {pattern!r}")


def _text_priority(size: int, rng: np.random.Generator) -> np.ndarray:
    """Lines of word-shaped bars, filled in reading order; texels outside words come last."""
    line_height, line_gap = 5, 5
    priority = np.full((size, size), np.inf)
    rank = 0.0
    first_line = int(rng.integers(2, 12))
    for top in range(first_line, size - line_height, line_height + line_gap):
        x = int(rng.integers(4, 16))
        while x < size - 8:
            width = int(rng.integers(6, 28))
            end = min(x + width, size - 4)
            columns = np.arange(x, end)
            # Column-major inside a word: a partly painted word is cut at a letter boundary.
            ranks = rank + np.arange(len(columns))[:, None] * line_height + np.arange(line_height)
            priority[top:top + line_height, x:end] = ranks.T
            rank += len(columns) * line_height
            x = end + int(rng.integers(4, 9))
    outside = ~np.isfinite(priority)
    y, x = np.nonzero(outside)
    priority[outside] = rank + np.hypot(y - size / 2, x - size / 2) * 10
    return priority


def paint_texture(colours: tuple[Colour, ...] | list[Colour], seed: int,
                  size: int = TEXTURE_SIZE) -> np.ndarray:
    """An (size, size, 3) uint8 texture with exactly the given colour shares."""
    if not colours:
        raise ValueError("a texture needs at least one colour")
    total = sum(c.share for c in colours if c.pattern != "background")
    if total > 1.0 + 1e-9:
        raise ValueError(f"colour shares add up to {total:.3f} > 1")
    rng = np.random.default_rng(seed)
    backgrounds = [c for c in colours if c.pattern == "background"] or [colours[0]]
    label = np.full((size, size), -1, dtype=int)
    flat = label.reshape(-1)
    for index, colour in enumerate(colours):
        if colour.pattern == "background":
            continue
        count = int(round(colour.share * size * size))
        priority = _priority(colour.pattern, size, rng).reshape(-1).copy()
        priority[flat >= 0] = np.inf
        chosen = np.argsort(priority, kind="stable")[:count]
        flat[chosen] = index
    flat[flat < 0] = colours.index(backgrounds[0])
    palette = np.array([c.rgb for c in colours], dtype=int)
    image = palette[label] + rng.integers(-PRINT_NOISE, PRINT_NOISE + 1, size=(size, size, 3))
    return np.clip(image, 0, 255).astype(np.uint8)


def colour_shares(image: np.ndarray, colours) -> np.ndarray:
    """Share of texels nearest to each listed colour (the check used by the tests)."""
    palette = np.array([c.rgb for c in colours], dtype=float)
    texels = image.reshape(-1, 3).astype(float)
    nearest = np.argmin(((texels[:, None, :] - palette[None]) ** 2).sum(axis=2), axis=1)
    return np.bincount(nearest, minlength=len(palette)) / len(texels)


def texture_seed(name: str) -> int:
    return zlib.crc32(name.encode())


def write_texture(model: ObjectModel, path: Path | None = None) -> Path:
    path = Path(path) if path is not None else (model.texture or model.folder / "texture.png")
    Image.fromarray(paint_texture(model.colours, texture_seed(model.name))).save(path, optimize=True)
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    directory = Path(argv[0]) if argv else None
    for model in _models_with_colours(directory):
        print(f"{model.name}: {write_texture(model)}")
    return 0


def _models_with_colours(directory):
    """Catalogue entries with colour shares; tolerant of a texture file that is not painted yet."""
    import yaml

    directory = Path(directory) if directory is not None else data_dirs.package_objects_dir()
    for spec_file in sorted(directory.glob("*/object.yaml")):
        spec = yaml.safe_load(spec_file.read_text())
        texture = (spec.get("appearance") or {}).get("texture")
        if texture and not (spec_file.parent / texture).exists():
            # load_object insists the texture exists; paint a placeholder first.
            Image.new("RGB", (1, 1)).save(spec_file.parent / texture)
        model = load_object(spec_file.parent)
        if model.colours:
            yield model


if __name__ == "__main__":
    sys.exit(main())
