"""Images of the cell: PNG files from the offscreen renderer (no imaging library needed)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import InputShapeError


def encode_png(image: npt.ArrayLike) -> bytes:
    """An 8-bit RGB image, shape (height, width, 3), as PNG bytes."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] == 0 or img.shape[1] == 0:
        raise InputShapeError(f"an RGB image must have shape (H, W, 3), got {img.shape}")
    h, w, _ = img.shape
    rows = np.zeros((h, 1 + 3 * w), dtype=np.uint8)  # filter byte 0 (None) per row
    rows[:, 1:] = img.reshape(h, 3 * w)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)  # 8 bit, truecolour
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )


def decode_png(data: bytes) -> npt.NDArray[np.uint8]:
    """Read back a PNG written by :func:`encode_png` (8-bit RGB, filter 0 only)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise InputShapeError("not a PNG file")
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            width, height = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + 3 * width)
    if np.any(rows[:, 0] != 0):
        raise InputShapeError("only PNGs without row filters can be read back")
    return rows[:, 1:].reshape(height, width, 3).copy()


def write_png(path: str | Path, image: npt.ArrayLike) -> Path:
    """Write an RGB image as a PNG file; returns the path."""
    out = Path(path)
    out.write_bytes(encode_png(image))
    return out
