"""The demo video's frame: a follow camera, the head cameras as insets, a top-down map with overlays.

Pure image work (NumPy and OpenCV, no MuJoCo): :class:`VideoOptions` (frame rate, size, playback
speed), :func:`frame_layout` (where each panel goes), :class:`TopDownView` (world metres to the
top-down panel's pixels), :func:`draw_overlay` (the plan, the footprints and the mapped grid drawn
over the top-down image) and :func:`compose` (the panels into one frame, with labels). The
renderer that fills the panels is ``envs.video_render``. What is drawn comes from the caller as an
:class:`Overlay` of plain arrays; nothing here reads or feeds a policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from envs.errors import ConfigError

MIN_SIZE = (320, 240)
"""The smallest frame ``(width, height)`` [px] whose panels stay readable."""
HEAD_ASPECT = 4 / 3
"""Width over height of a head-camera inset (the head cameras' 320 x 240)."""
_COLOURS = {  # RGB
    "plan": (0, 200, 255),
    "footprint": (255, 230, 0),
    "goal": (40, 220, 60),
    "occupied": (230, 0, 120),
    "known": (120, 170, 255),
    "text": (255, 255, 255),
    "label_bg": (20, 20, 20),
}


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> ``(1280, 720)`` [px]; ConfigError naming the form on anything else."""
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = None
    if not sep or size is None:
        raise ConfigError(f"video size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 1280x720")
    return size


@dataclass(frozen=True)
class VideoOptions:
    """How the demo video is made.

    Attributes:
        fps: frames taken per simulated second [Hz], > 0 and at most the control rate; a few keep
            the video cheap beside the episode.
        size: the frame's ``(width, height)`` [px], both even (H.264 needs it), at least
            ``MIN_SIZE``.
        speed: playback speed over real time (the file's frame rate is ``fps * speed``), > 0.
        still_s: simulated time of the frame also saved as a PNG beside the video [s], or None.
    """

    fps: float = 5.0
    size: tuple[int, int] = (1280, 720)
    speed: float = 2.0
    still_s: float | None = 60.0

    def __post_init__(self) -> None:
        if not (isinstance(self.fps, (int, float)) and math.isfinite(self.fps) and 0 < self.fps <= 100):
            raise ConfigError(f"video fps must be a number in (0, 100] [Hz], got {self.fps!r}")
        if not (isinstance(self.speed, (int, float)) and math.isfinite(self.speed) and self.speed > 0):
            raise ConfigError(f"video speed must be a positive number, got {self.speed!r}")
        w, h = self.size
        if w < MIN_SIZE[0] or h < MIN_SIZE[1] or w % 2 or h % 2 or w < h:
            raise ConfigError(
                f"video size {w}x{h}: width and height must be even, at least "
                f"{MIN_SIZE[0]}x{MIN_SIZE[1]}, and the width at least the height [px]"
            )
        if self.still_s is not None and not self.still_s >= 0:
            raise ConfigError(f"video still_s must be >= 0 [s] or None, got {self.still_s!r}")


@dataclass(frozen=True)
class Rect:
    """A panel's place in the frame [px]: top-left corner ``(x, y)``, width, height."""

    x: int
    y: int
    w: int
    h: int

    def region(self) -> tuple[slice, slice]:
        """The frame's ``[rows, cols]`` slices of the panel."""
        return np.s_[self.y : self.y + self.h, self.x : self.x + self.w]


@dataclass(frozen=True)
class FrameLayout:
    """Where the panels go.

    The follow camera fills the left; the right column holds the top-down view (square), its
    legend's strip, and the two head cameras side by side.

    Attributes:
        size: the frame ``(width, height)`` [px].
        follow: the follow camera's panel.
        top_down: the top-down panel (square).
        legend: the strip under it holding its colour key.
        heads: robot 1's and robot 2's head-camera insets.
    """

    size: tuple[int, int]
    follow: Rect
    top_down: Rect
    legend: Rect
    heads: tuple[Rect, Rect]


LEGEND_FRACTION = 0.05
"""The legend strip's height over the frame's."""


def frame_layout(size: tuple[int, int]) -> FrameLayout:
    """The panels of a frame of ``size`` [px] (see :class:`FrameLayout`).

    The right column is 40 % of the width, or narrower where the square top-down panel, the legend
    strip and the head insets below them (half the column wide each, 4:3) would not fit the height.
    """
    w, h = size
    strip = max(12, round(LEGEND_FRACTION * h))
    side = min(round(0.4 * w), math.floor((h - strip) / (1 + 0.5 / HEAD_ASPECT)))
    side -= side % 2
    head_w = side // 2
    head_h = int(head_w / HEAD_ASPECT)
    x = w - side
    y = side + strip
    heads = (Rect(x, y, head_w, head_h), Rect(x + head_w, y, side - head_w, head_h))
    return FrameLayout(size, Rect(0, 0, x, h), Rect(x, 0, side, side), Rect(x, side, side, strip), heads)


@dataclass(frozen=True)
class TopDownView:
    """A square top-down panel over a room: world metres to pixels, the room centred, north up.

    Attributes:
        room: ``(x_min, y_min, x_max, y_max)`` shown [m] (the panel's margin added around it).
        side: the panel's side [px].
        margin: space kept around the room [m] (the walls).
    """

    room: tuple[float, float, float, float]
    side: int
    margin: float = 0.15

    @property
    def scale(self) -> float:
        """Pixels per metre."""
        x0, y0, x1, y1 = self.room
        return self.side / (max(x1 - x0, y1 - y0) + 2 * self.margin)

    @property
    def centre(self) -> tuple[float, float]:
        """The world point at the panel's centre [m]."""
        x0, y0, x1, y1 = self.room
        return 0.5 * (x0 + x1), 0.5 * (y0 + y1)

    @property
    def half_extent(self) -> float:
        """Half the side of the square of the world the panel shows [m]."""
        return 0.5 * self.side / self.scale

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """World points ``(..., 2)`` [m] to pixel coordinates ``(..., 2)`` (column, row), floats."""
        xy = np.asarray(xy, dtype=float)
        cx, cy = self.centre
        col = 0.5 * self.side + (xy[..., 0] - cx) * self.scale
        row = 0.5 * self.side - (xy[..., 1] - cy) * self.scale
        return np.stack([col, row], axis=-1)

    def pixel_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World ``(x, y)`` of every pixel's centre, ``(side, side)`` each [m]."""
        cx, cy = self.centre
        k = (np.arange(self.side) + 0.5 - 0.5 * self.side) / self.scale
        return np.meshgrid(cx + k, cy - k)


@dataclass(frozen=True, eq=False)
class MappedGrid:
    """An occupancy grid placed in the world, for display.

    Attributes:
        occupied: ``(ny, nx)`` boolean, row = y.
        known: ``(ny, nx)`` boolean, cells observed at least once.
        resolution: cell side [m].
        origin: the lower-left corner of cell ``(0, 0)`` in the grid's frame [m].
        frame: the world pose ``(x, y, yaw)`` of the grid's frame [m, m, rad].
    """

    occupied: np.ndarray
    known: np.ndarray
    resolution: float
    origin: tuple[float, float]
    frame: tuple[float, float, float]

    @property
    def geometry(self) -> tuple:
        """What places the cells in the world: one cell index serves every grid of one geometry."""
        return self.occupied.shape, self.resolution, tuple(self.origin), tuple(self.frame)

    def cell_index(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The flat cell index (row-major) of each world point [m]; -1 off the grid."""
        fx, fy, yaw = self.frame
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = c * (x - fx) + s * (y - fy), -s * (x - fx) + c * (y - fy)
        col = np.floor((u - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((v - self.origin[1]) / self.resolution).astype(np.int64)
        ny, nx = self.occupied.shape
        on = (row >= 0) & (row < ny) & (col >= 0) & (col < nx)
        return np.where(on, row * nx + col, -1)

    def classes(self, index: np.ndarray) -> np.ndarray:
        """Per :meth:`cell_index` entry: 0 off the grid or unknown, 1 known free, 2 occupied."""
        flat = np.where(self.occupied, 2, self.known.astype(np.uint8)).astype(np.uint8).ravel()
        return np.append(flat, np.uint8(0))[index]  # index -1 picks the appended 0

    def lookup(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(occupied, known)`` at world points [m]; points off the grid are neither."""
        classes = self.classes(self.cell_index(x, y))
        return classes == 2, classes >= 1


@dataclass(frozen=True, eq=False)
class Overlay:
    """What the top-down panel draws over the rendered room, all in world coordinates [m].

    Attributes:
        plan: ``(N, 2)`` the planned table-centre path, or empty.
        footprints: ``(4, 2)`` polygons of the pair where it believes it is.
        goal: ``(4, 2)`` polygons of the pair at the goal.
        grid: the occupancy grid the pair has mapped, or None.
    """

    plan: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    footprints: tuple[np.ndarray, ...] = ()
    goal: tuple[np.ndarray, ...] = ()
    grid: MappedGrid | None = None


_CLASS_TINTS = {1: (_COLOURS["known"], 0.25), 2: (_COLOURS["occupied"], 0.6)}
"""The colour and its opacity over a pixel of each grid class: known free, occupied."""


def _blend_classes(image: np.ndarray, classes: np.ndarray) -> None:
    """Tints each pixel by its grid class (:meth:`MappedGrid.classes`), in place."""
    for k, (colour, alpha) in _CLASS_TINTS.items():
        mask = (classes == k).view(np.uint8)
        if mask.any():
            tinted = cv2.addWeighted(image, 1.0 - alpha, np.full_like(image, colour), alpha, 0.0)
            cv2.copyTo(tinted, mask, image)  # where the mask is set (OpenCV: ten times numpy's copyto)


def _polylines(image: np.ndarray, view: TopDownView, polys, colour, closed: bool, width: int) -> None:
    pts = [np.round(view.to_pixels(p) * 4).astype(np.int32) for p in polys if len(p) >= 2]
    if pts:  # 2 fractional bits: sub-pixel positions, anti-aliased
        cv2.polylines(image, pts, closed, colour, width, cv2.LINE_AA, shift=2)


def draw_overlay(
    image: np.ndarray, view: TopDownView, overlay: Overlay, index: np.ndarray | None = None
) -> None:
    """Draws the mapped grid, the goal, the plan and the footprints over a top-down image, in place.

    Args:
        image: ``(side, side, 3)`` uint8 RGB, the rendered room.
        view: the panel's view.
        overlay: what to draw.
        index: ``overlay.grid.cell_index(*view.pixel_centres())``, when the caller keeps it: it is
            the same for every grid of one geometry (a tenth of a frame's drawing saved).
    """
    width = max(1, round(view.side / 256))
    if overlay.grid is not None:
        if index is None:
            index = overlay.grid.cell_index(*view.pixel_centres())
        _blend_classes(image, overlay.grid.classes(index))
    _polylines(image, view, overlay.goal, _COLOURS["goal"], True, width)
    _polylines(image, view, [overlay.plan], _COLOURS["plan"], False, 2 * width)
    _polylines(image, view, overlay.footprints, _COLOURS["footprint"], True, width)


def _label(image: np.ndarray, text: str, corner: tuple[int, int], scale: float) -> None:
    """White text on a dark band at ``corner`` (top-left, px), in place."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    thick = max(1, round(scale * 2))
    (tw, th), base = cv2.getTextSize(text, font, scale, thick)
    x, y = corner
    pad = max(2, round(4 * scale))
    cv2.rectangle(image, (x, y), (x + tw + 2 * pad, y + th + base + 2 * pad), _COLOURS["label_bg"], -1)
    cv2.putText(image, text, (x + pad, y + pad + th), font, scale, _COLOURS["text"], thick, cv2.LINE_AA)


LEGEND = (("plan", "plan"), ("footprint", "believed pair"), ("goal", "goal"),
          ("occupied", "mapped obstacle"), ("known", "mapped free"))  # fmt: skip
"""The top-down panel's legend: colour key and words."""


def _legend(image: np.ndarray, rect: Rect) -> None:
    """The colour key in its strip, its text scaled to fit the strip's width, in place."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    image[rect.region()] = _COLOURS["label_bg"]
    probe, _ = cv2.getTextSize("  ".join(words for _, words in LEGEND), font, 1.0, 2)
    scale = min(0.6 * rect.h / probe[1], 0.8 * rect.w / (probe[0] + 3 * probe[1] * len(LEGEND)))
    thick = max(1, round(1.5 * scale))
    x, y = rect.x + 6, rect.y + (rect.h + round(probe[1] * scale)) // 2
    for key, words in LEGEND:
        (tw, th), _ = cv2.getTextSize(words, font, scale, thick)
        cv2.rectangle(image, (x, y - th), (x + th, y), _COLOURS[key], -1)
        cv2.putText(image, words, (x + th + 4, y), font, scale, _COLOURS["text"], thick, cv2.LINE_AA)
        x += th + tw + max(8, round(2 * th))


def _fit(image: np.ndarray, rect: Rect) -> np.ndarray:
    """An image resized to a panel (area averaging when shrinking)."""
    if image.shape[:2] == (rect.h, rect.w):
        return image
    shrink = image.shape[0] > rect.h
    return cv2.resize(image, (rect.w, rect.h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def compose(
    layout: FrameLayout,
    follow: np.ndarray,
    top_down: np.ndarray,
    heads: tuple[np.ndarray, np.ndarray],
    caption: str = "",
    head_names: tuple[str, str] = ("r1 head camera", "r2 head camera"),
) -> np.ndarray:
    """The frame: each panel's image placed (resized where its size differs) and labelled.

    Args:
        layout: the panels (:func:`frame_layout`).
        follow: the follow camera's RGB image.
        top_down: the top-down RGB image, overlays drawn.
        heads: the two head cameras' RGB images (any size: resized to the insets).
        caption: the line written over the follow camera (time, what the pair does).
        head_names: the insets' labels.

    Returns:
        ``(height, width, 3)`` uint8 RGB.
    """
    w, h = layout.size
    frame = np.zeros((h, w, 3), dtype=np.uint8)
    scale = max(0.35, h / 1440)
    panels = ((layout.follow, follow), (layout.top_down, top_down), *zip(layout.heads, heads, strict=True))
    for rect, image in panels:
        frame[rect.region()] = _fit(np.asarray(image, dtype=np.uint8)[..., :3], rect)
    if caption:
        _label(frame, caption, (layout.follow.x + 8, layout.follow.y + 8), 1.4 * scale)
    _label(frame, "top-down: plan, footprints, mapped grid", (layout.top_down.x + 4, 4), scale)
    _legend(frame, layout.legend)
    for rect, name in zip(layout.heads, head_names, strict=True):
        _label(frame, name, (rect.x + 4, rect.y + 4), scale)
    return frame
