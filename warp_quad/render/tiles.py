"""Several worlds side by side: tile equally sized views into one frame, row-major."""

from __future__ import annotations

import math

import numpy as np


def grid_shape(count: int) -> tuple[int, int]:
    """(rows, columns) of a near-square grid for ``count`` views, wider than tall."""
    columns = math.ceil(math.sqrt(count))
    return math.ceil(count / columns), columns


def tile_size(width: int, height: int, count: int) -> tuple[int, int]:
    """Size (width, height) of each view so that the grid fills a width x height frame."""
    rows, columns = grid_shape(count)
    return width // columns, height // rows


def tile(views: list[np.ndarray], width: int, height: int) -> np.ndarray:
    """One width x height RGB frame holding ``views`` (all of one size) in a grid; unused cells stay black."""
    rows, columns = grid_shape(len(views))
    frame = np.zeros((height, width, 3), dtype=np.uint8)
    view_h, view_w = views[0].shape[:2]
    for k, view in enumerate(views):
        r, c = divmod(k, columns)
        frame[r * view_h : (r + 1) * view_h, c * view_w : (c + 1) * view_w] = view
    return frame
