"""Reading the images of ROS ``map_server`` maps: PGM (P5/P2) by hand, the other formats with cv2."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from envs.errors import MapError

_PGM_WHITESPACE = b" \t\r\n\v\f"


def _pgm_tokens(data: bytes, count: int) -> tuple[list[bytes], int]:
    """The first ``count`` header tokens of a PGM file (comments skipped) and the end offset."""
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < count:
        while i < len(data) and data[i] in _PGM_WHITESPACE:
            i += 1
        if i < len(data) and data[i : i + 1] == b"#":
            while i < len(data) and data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        if i >= len(data):
            raise MapError(f"PGM header truncated: found {len(tokens)} of {count} header fields")
        j = i
        while j < len(data) and data[j] not in _PGM_WHITESPACE and data[j : j + 1] != b"#":
            j += 1
        tokens.append(data[i:j])
        i = j
    return tokens, i


def read_pgm(path: str | Path) -> tuple[np.ndarray, int]:
    """Read a binary (P5) or ASCII (P2) PGM image.

    Args:
        path: the file.

    Returns:
        ``(image, maxval)``: an ``(height, width)`` integer array, row 0 at the top, and the
        image's maximal grey value.

    Raises:
        MapError: when the file is unreadable, not a PGM, or truncated.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise MapError(f"{path}: cannot read the PGM image ({exc})") from exc
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise MapError(f"{path}: not a PGM image (magic {magic!r}; valid: b'P5' binary, b'P2' ASCII)")
    try:
        tokens, end = _pgm_tokens(data[2:], 3)
        width, height, maxval = (int(t) for t in tokens)
    except ValueError as exc:
        raise MapError(f"{path}: malformed PGM header (width, height, maxval): {exc}") from exc
    except MapError as exc:
        raise MapError(f"{path}: {exc}") from exc
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapError(
            f"{path}: bad PGM header: width {width} and height {height} must be > 0, "
            f"maxval {maxval} in 1..65535"
        )
    body = data[2 + end + 1 :]
    if magic == b"P5":
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = width * height * dtype.itemsize
        if len(body) < need:
            raise MapError(
                f"{path}: truncated PGM: {len(body)} bytes of pixel data, expected {need} "
                f"({width} x {height})"
            )
        image = np.frombuffer(body[:need], dtype=dtype).reshape(height, width).astype(np.int64)
    else:
        try:
            values = [int(t) for t in body.split()]
        except ValueError as exc:
            raise MapError(f"{path}: non-integer pixel in ASCII PGM: {exc}") from exc
        if len(values) < width * height:
            raise MapError(
                f"{path}: truncated PGM: {len(values)} pixels, expected {width * height} ({width} x {height})"
            )
        image = np.array(values[: width * height], dtype=np.int64).reshape(height, width)
    if image.size and (image.min() < 0 or image.max() > maxval):
        raise MapError(f"{path}: PGM pixel values must lie in 0..{maxval}")
    return image, maxval


def read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None, int]:
    """Grey image (row 0 at the top), optional alpha and maximal value."""
    if path.suffix.lower() in (".pgm", ".pnm"):
        image, maxval = read_pgm(path)
        return image, None, maxval
    if not path.is_file():
        raise MapError(f"{path}: map image not found")
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise MapError(f"{path}: cannot decode the map image (valid: PGM, PNG, or any cv2 format)")
    maxval = 65535 if raw.dtype == np.uint16 else 255
    if raw.dtype not in (np.uint8, np.uint16):
        raise MapError(f"{path}: map image must be 8- or 16-bit, got {raw.dtype}")
    raw = raw.astype(np.int64)
    if raw.ndim == 2:
        return raw, None, maxval
    if raw.shape[2] == 4:
        return raw[:, :, :3].mean(axis=2), raw[:, :, 3], maxval
    return raw[:, :, :3].mean(axis=2), None, maxval
