"""Video files from frames: MP4 (H.264 through imageio-ffmpeg) or an animated GIF (Pillow).

:class:`VideoWriter` takes ``(H, W, 3)`` uint8 frames one at a time. The format follows the
file's suffix, so a temporary file ``x.tmp.mp4`` (``lsrc_env.fileio.staged_outputs``) is
written as MP4. MP4 streams each frame to ffmpeg (the binary that the imageio-ffmpeg wheel
ships); a GIF keeps every frame, quantised to 256 colours (H·W bytes each), until
:meth:`VideoWriter.close` writes the file, so it suits short clips.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["VIDEO_SUFFIXES", "VideoWriter"]

VIDEO_SUFFIXES = (".mp4", ".gif")


class VideoWriter:
    """Frames to ``path`` at ``fps`` frames per second (a context manager).

    Args:
        path: ``*.mp4`` or ``*.gif``.
        fps: playback rate [frames/s] (> 0; a GIF stores whole centiseconds per frame).

    Raises:
        ValueError: another suffix, or ``fps`` not finite and > 0.
        ImportError: MP4 without imageio and imageio-ffmpeg installed.
    """

    def __init__(self, path: str | os.PathLike, fps: float) -> None:
        self.path = Path(path)
        self.suffix = self.path.suffix.lower()
        if self.suffix not in VIDEO_SUFFIXES:
            raise ValueError(f"video path must end in {' or '.join(VIDEO_SUFFIXES)}, got "
                             f"{os.fspath(path)!r}")
        if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be finite and > 0, got {fps!r}")
        self.fps = float(fps)
        self.frames = 0
        self._shape: tuple[int, ...] | None = None
        self._gif: list[Any] = []
        self._mp4: Any = None
        if self.suffix == ".mp4":
            import imageio.v2 as imageio

            # yuv420p plays everywhere; frames whose sides are multiples of 16 are not
            # resized (the renderer's are).
            self._mp4 = imageio.get_writer(self.path, format="FFMPEG", mode="I", fps=self.fps,
                                           codec="libx264", pixelformat="yuv420p",
                                           macro_block_size=16, ffmpeg_log_level="error",
                                           output_params=["-crf", "20"])

    def append(self, frame: np.ndarray) -> None:
        """Add one frame, (H, W, 3) uint8, the size of the first."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"frame must be an (H, W, 3) uint8 array, got {frame.dtype} "
                             f"{frame.shape}")
        if self._shape is None:
            self._shape = frame.shape
        elif frame.shape != self._shape:
            raise ValueError(f"frame {self.frames} has shape {frame.shape}; the video's frames "
                             f"are {self._shape}")
        if self._mp4 is not None:
            self._mp4.append_data(frame)
        else:
            from PIL import Image

            self._gif.append(Image.fromarray(frame).quantize(
                256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))
        self.frames += 1

    def close(self) -> None:
        """Finish the file (a GIF is written now)."""
        if self._mp4 is not None:
            self._mp4.close()
            self._mp4 = None
        elif self._gif:
            first, *rest = self._gif
            first.save(self.path, format="GIF", save_all=True, append_images=rest,
                       duration=round(1000.0 / self.fps), loop=0)
            self._gif = []

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
