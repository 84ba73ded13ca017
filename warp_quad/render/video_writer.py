"""MP4 (H.264 through imageio-ffmpeg, whose wheel ships ffmpeg) or GIF output, written atomically.

Frames stream to a temporary file next to the output, which replaces the output only when the whole video is
written: an interrupted run leaves no partial video and never touches an existing one.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from warp_quad.utils.atomic_io import atomic_path

VIDEO_FORMATS = (".mp4", ".gif")


class MissingVideoDependency(RuntimeError):
    """imageio / imageio-ffmpeg are not installed (the optional [video] extra)."""


def check_video_path(path: str | Path, width: int, height: int) -> None:
    """ValueError naming the problem, before any simulation: extension, and even sizes for H.264."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_FORMATS:
        raise ValueError(
            f"--video {str(path)!r}: unknown video extension {path.suffix!r}; use {' or '.join(VIDEO_FORMATS)}"
        )
    if path.is_dir():
        raise ValueError(f"--video {str(path)!r} is a directory, expected a file name")
    if path.suffix.lower() == ".mp4" and (width % 2 or height % 2):
        raise ValueError(f"MP4 (H.264) needs an even width and height, got {width}x{height}")
    try:
        import imageio  # noqa: F401

        if path.suffix.lower() == ".mp4":
            import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise MissingVideoDependency('videos need imageio and imageio-ffmpeg: pip install -e ".[video]"') from None


@contextlib.contextmanager
def video_writer(path: str | Path, fps: float) -> Iterator:
    """Yield ``append(frame)`` for RGB uint8 frames [H, W, 3]; the file appears when the block ends cleanly."""
    path = Path(path)
    with atomic_path(path) as temp:
        if path.suffix.lower() == ".gif":
            frames: list[np.ndarray] = []
            yield frames.append
            import imageio.v3 as iio

            # GIF frame times are in 1/100 s; loop forever as web pages expect
            iio.imwrite(temp, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            import imageio.v2 as imageio

            writer = imageio.get_writer(
                temp,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                quality=7,
                macro_block_size=2,
                pixelformat="yuv420p",
                ffmpeg_log_level="error",
            )
            try:
                yield writer.append_data
            finally:
                writer.close()
