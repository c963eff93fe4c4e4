"""The picture of the two eyes: `BinocularEnv(render_mode="rgb_array").render()`'s frames.

Three panels side by side, each the size of a view: the left eye's view, a red/cyan anaglyph of
the two eyes (the left eye in red, the right eye in green and blue: where the eyes see the
same thing it is gray, so a fused stimulus looks gray and a disparity shows as red and cyan
fringes), and the right eye's view. On the eye views each scale's window is outlined: the
smallest window of several (the fine scale's) in yellow, the others (the coarse scale's) in
cyan, as in the top row of the `aec replay` GIFs.
"""

from __future__ import annotations

from typing import Sequence, Tuple

import numpy as np

__all__ = ["COARSE", "FINE", "binocular_frame"]

# Outline colours: the smallest window of several (the fine scale's), and every other one.
FINE, COARSE = (255, 255, 0), (0, 255, 255)


def _gray(view: np.ndarray) -> np.ndarray:
    return np.rint(np.clip(view, 0.0, 1.0) * 255.0).astype(np.uint8)


def _outline(panel: np.ndarray, x: int, y: int, side: int, colour) -> None:
    """Draws the one-pixel border of the `side` px square at `(x, y)` into `panel`."""
    x1, y1 = x + side - 1, y + side - 1
    panel[y, x : x1 + 1] = colour
    panel[y1, x : x1 + 1] = colour
    panel[y : y1 + 1, x] = colour
    panel[y : y1 + 1, x1] = colour


def binocular_frame(
    left: np.ndarray,
    right: np.ndarray,
    windows: Sequence[Tuple[str, int, int, int]] = (),
) -> np.ndarray:
    """The uint8 ``(H, 3 W, 3)`` frame of two ``(H, W)`` views in [0, 1] (values outside clip).

    `windows` lists ``(scale name, x, y, side)`` in view pixels (top-left corner), as
    ``BinocularEnv.windows``; they are outlined on the two eye views, the smallest of several
    in yellow (`FINE`) and the others in cyan (`COARSE`), smaller ones drawn over larger ones.
    """
    left, right = np.asarray(left), np.asarray(right)
    if left.ndim != 2 or left.shape != right.shape:
        raise ValueError(
            f"the views must be two 2-D arrays of one shape, got {left.shape} and {right.shape}"
        )
    height, width = left.shape
    for name, x, y, side in windows:
        if side < 1 or x < 0 or y < 0 or x + side > width or y + side > height:
            raise ValueError(
                f"window {name!r} at ({x}, {y}) of side {side} is not inside the "
                f"{width} x {height} view"
            )
    gray_left, gray_right = _gray(left), _gray(right)
    eyes = [np.repeat(gray[:, :, None], 3, axis=2) for gray in (gray_left, gray_right)]
    smallest = min((side for *_, side in windows), default=0)
    for name, x, y, side in sorted(windows, key=lambda w: -w[3]):
        colour = FINE if side == smallest and len(windows) > 1 else COARSE
        for panel in eyes:
            _outline(panel, x, y, side, colour)
    anaglyph = np.stack([gray_left, gray_right, gray_right], axis=2)
    return np.concatenate([eyes[0], anaglyph, eyes[1]], axis=1)
