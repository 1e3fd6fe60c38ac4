"""Videos of runs from the plant's camera: MP4 through imageio-ffmpeg when installed
(``pip install kinodyn[video]``), otherwise an animated GIF through Pillow."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


class VideoRecorder:
    """Grab a frame every ``1/fps`` seconds of simulated time (use as ``on_tick``).

    Rendering uses PyBullet's TinyRenderer on the CPU: about 70 ms a frame at 480x360 on a
    2-core machine, so a 31 s run at 25 fps (775 frames) adds about a minute.
    """

    def __init__(self, fps: int, width: int, height: int, time_step: float) -> None:
        self.fps, self.width, self.height = fps, width, height
        self.every = max(1, int(round(1.0 / (fps * time_step))))
        self.frames: list[np.ndarray] = []

    def __call__(self, tick: int, plant: Any) -> None:
        if tick % self.every == 0:
            self.frames.append(plant.camera_image(self.width, self.height))

    def save(self, stem: Path) -> Path:
        """Write ``stem.mp4`` (or ``stem.gif`` without an encoder); returns the path."""
        if not self.frames:
            raise ValueError("no frames were recorded")
        try:
            import imageio.v2 as imageio
            import imageio_ffmpeg  # noqa: F401  (the encoder binary ships in this wheel)

            path = stem.with_suffix(".mp4")
            frames: list[Any] = list(self.frames)
            imageio.mimwrite(path, frames, fps=self.fps, macro_block_size=8)
            return path
        except ImportError:
            from PIL import Image

            path = stem.with_suffix(".gif")
            images = [Image.fromarray(f) for f in self.frames]
            images[0].save(
                path, save_all=True, append_images=images[1:], duration=int(1000 / self.fps), loop=0
            )
            return path
