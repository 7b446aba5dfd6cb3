"""Top view of the society as an RGB array, and a dependency-free PNG writer."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

U8 = NDArray[np.uint8]

FLOOR = (250, 250, 245)
WALL = (120, 120, 120)
COCKROACH = (130, 60, 20)
RESTING = (80, 35, 10)
ROBOT = (30, 90, 200)
TRAIL_C = (215, 190, 170)
TRAIL_R = (170, 190, 230)


def top_view(
    arena_radius: float,
    shelters: Sequence[tuple[float, float, float]],
    shelter_light: Sequence[float],
    cockroaches: NDArray[np.float64],
    resting: NDArray[np.bool_],
    robots: NDArray[np.float64],
    robot_heading: NDArray[np.float64],
    robot_size: tuple[float, float] = (41.0, 30.0),
    cockroach_radius: float = 10.0,
    trails: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]] = (),
    pixels: int = 400,
) -> U8:
    """Draw the arena from above (pixels x pixels x 3, uint8).

    Shelters are shaded by their centre light (darker = darker shelter), cockroaches
    are brown discs (resting ones darker), robots blue rectangles with a white mark at
    the front.  ``trails`` is a sequence of (cockroach xy, robot xy) of past steps.
    """
    scale = pixels / (2.0 * arena_radius * 1.04)
    ys, xs = np.mgrid[0:pixels, 0:pixels]
    wx = (xs + 0.5 - pixels / 2) / scale
    wy = (pixels / 2 - ys - 0.5) / scale
    img = np.full((pixels, pixels, 3), 255, dtype=np.uint8)
    r2 = wx * wx + wy * wy
    img[r2 <= arena_radius**2] = FLOOR
    ring = (r2 > arena_radius**2) & (r2 <= (arena_radius * 1.02) ** 2)
    img[ring] = WALL
    for (sx, sy, sr), light in zip(shelters, shelter_light, strict=True):
        d = np.hypot(wx - sx, wy - sy)
        inside = d < sr
        shade = light + (0.8 - light) * d / sr
        grey = (np.clip(shade, 0, 1) * 230).astype(np.uint8)
        for ch in range(3):
            img[..., ch] = np.where(inside, grey, img[..., ch])
    for cxy, rxy in trails:
        _dots(img, cxy, 1.5 / scale, TRAIL_C, wx, wy)
        _dots(img, rxy, 1.5 / scale, TRAIL_R, wx, wy)
    for (x, y), rest in zip(cockroaches, resting, strict=True):
        _disc(img, x, y, cockroach_radius, RESTING if rest else COCKROACH, wx, wy)
    length, width = robot_size
    for (x, y), phi in zip(robots, robot_heading, strict=True):
        fx, fy = np.cos(phi), np.sin(phi)
        dx, dy = wx - x, wy - y
        along = dx * fx + dy * fy
        across = dx * fy - dy * fx
        body = (np.abs(along) <= length / 2) & (np.abs(across) <= width / 2)
        img[body] = ROBOT
        nose = (along > length / 4) & (along <= length / 2) & (np.abs(across) <= width / 6)
        img[nose] = (255, 255, 255)
    return img


def _disc(
    img: U8,
    x: float,
    y: float,
    radius: float,
    color: tuple[int, int, int],
    wx: NDArray[np.float64],
    wy: NDArray[np.float64],
) -> None:
    img[(wx - x) ** 2 + (wy - y) ** 2 <= radius * radius] = color


def _dots(
    img: U8,
    xy: NDArray[np.float64],
    radius: float,
    color: tuple[int, int, int],
    wx: NDArray[np.float64],
    wy: NDArray[np.float64],
) -> None:
    pixels = img.shape[0]
    scale = 1.0 / (wx[0, 1] - wx[0, 0])
    for x, y in np.asarray(xy).reshape(-1, 2):
        col = int((x * scale) + pixels / 2)
        row = int(pixels / 2 - y * scale)
        if 0 <= row < pixels and 0 <= col < pixels:
            img[row, col] = color


def write_png(path: str | Path, rgb: U8) -> Path:
    """Write an RGB uint8 image as a PNG file (no third-party library)."""
    height, width, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[row].tobytes() for row in range(height))

    def chunk(tag: bytes, data: bytes) -> bytes:
        body = tag + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    out = Path(path)
    out.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
    return out
