"""Videos of runs from the plant's camera, frames streamed to the encoder as they are drawn.

Each frame (rendered at the video's frame rate only, not every tick) shows the arm in blue on
the grey floor, with 2-D overlays drawn from the camera's own projection: the goal markers
(the current one larger), the desired hand path (dark) and the actual hand trail so far
(orange), and the time and goal. MP4 through imageio-ffmpeg (``pip install -e ".[video]"``,
installed by the dev extra), streamed, so memory does not grow with the run's length; without
an encoder, an animated GIF through Pillow from JPEG-compressed frames held in memory.

Rendering uses PyBullet's TinyRenderer on the CPU: ~57 ms a frame at 480 × 360 on this 2-core
machine, so a 31 s run at 25 fps (775 frames) adds about 45 s (docs/watching.md).
"""

from __future__ import annotations

import os
import tempfile
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

#: The camera the frames are taken from (as ``PyBulletPlant.camera_image`` takes them).
CAMERA: dict[str, Any] = {
    "target": (0.3, 0.0, 0.4),
    "distance": 1.6,
    "yaw": 50.0,
    "pitch": -25.0,
    "fov": 45.0,
}
ARM_RGBA = (0.0, 0.45, 0.70, 1.0)  # Okabe-Ito blue, apart from the grey floor


class VideoRecorder:
    """Grab a frame every ``1/fps`` seconds of simulated time (use as ``on_tick``) and stream it
    to the encoder; :meth:`save` moves the finished file into the run folder.

    Args:
        fps, width, height: the video's frame rate [1/s] and size [pixels].
        time_step: the run's tick [s].
        plan: the run's :class:`~kinodyn.loop.plan.Plan` (goals, desired path, switch times) for the
            overlays; ``None`` draws the arm only.
        title: a line of text drawn on every frame (the experiment's name).
    """

    def __init__(
        self, fps: int, width: int, height: int, time_step: float, plan: Any = None,
        title: str = "",
    ) -> None:  # fmt: skip
        self.fps, self.width, self.height = fps, width, height
        self.time_step = time_step
        self.every = max(1, int(round(1.0 / (fps * time_step))))
        self.plan, self.title = plan, title
        self.count = 0
        self._writer: Any = None
        self._jpegs: list[bytes] = []  # the GIF fallback's frames, compressed
        self._tmp: Path | None = None
        self._trail: list[np.ndarray] = []
        self._projection: np.ndarray | None = None
        self._colored = False
        self.last_frame: np.ndarray | None = None

    # ------------------------------------------------------------------ per tick
    def __call__(self, tick: int, plant: Any) -> None:
        if tick % self.every:
            return
        if not self._colored:
            plant.set_arm_color(ARM_RGBA)
            self._colored = True
        frame = plant.camera_image(self.width, self.height, **CAMERA)
        self._trail.append(np.asarray(plant.frame_position(), dtype=float))
        frame = self._overlay(frame, plant, tick)
        self._write(frame)
        self.last_frame = frame  # the newest frame as written (for a look, or a test)
        self.count += 1

    def _matrix(self, plant: Any) -> np.ndarray:
        """P·V of the camera (OpenGL column-major matrices from PyBullet), (4, 4)."""
        if self._projection is None:
            p = plant.client
            c = CAMERA
            view = p.computeViewMatrixFromYawPitchRoll(list(c["target"]), c["distance"], c["yaw"],
                                                       c["pitch"], 0.0, 2)  # fmt: skip
            proj = p.computeProjectionMatrixFOV(c["fov"], self.width / self.height, 0.05, 10.0)
            V = np.array(view).reshape(4, 4).T
            P = np.array(proj).reshape(4, 4).T
            self._projection = P @ V
        return self._projection

    def _pixels(self, plant: Any, points: np.ndarray) -> list[tuple[float, float]]:
        pts = np.atleast_2d(points)
        clip = self._matrix(plant) @ np.c_[pts, np.ones(len(pts))].T
        ndc = clip[:3] / clip[3]
        x = (ndc[0] + 1.0) * 0.5 * self.width
        y = (1.0 - ndc[1]) * 0.5 * self.height
        return list(zip(x.tolist(), y.tolist()))

    def _overlay(self, frame: np.ndarray, plant: Any, tick: int) -> np.ndarray:
        from PIL import Image, ImageDraw

        img = Image.fromarray(frame)
        draw = ImageDraw.Draw(img)
        t = tick * self.time_step
        text = f"{self.title}   t = {t:.2f} s" if self.title else f"t = {t:.2f} s"
        if self.plan is not None:
            plan = self.plan
            step = max(1, len(plan.p) // 400)
            draw.line(self._pixels(plant, plan.p[::step]), fill=(40, 40, 40), width=1)
            k = int(np.searchsorted(plan.switch_times, t + 1e-9, side="right")) - 1
            k = max(0, min(k, len(plan.goals) - 1))
            for i, (u, v) in enumerate(self._pixels(plant, plan.goals)):
                r = 7 if i == k else 4
                color = (204, 121, 167) if i == k else (0, 158, 115)
                draw.ellipse((u - r, v - r, u + r, v + r), fill=color, outline=(0, 0, 0))
            text += f"   goal {k + 1} of {len(plan.goals)}"
        if len(self._trail) > 1:
            draw.line(self._pixels(plant, np.array(self._trail)), fill=(213, 94, 0), width=2)
        draw.rectangle((0, 0, self.width, 18), fill=(255, 255, 255))
        draw.text((6, 2), text, fill=(0, 0, 0), font=_caption_font())
        return np.asarray(img)

    # ------------------------------------------------------------------ output
    def _write(self, frame: np.ndarray) -> None:
        if self._writer is None and not self._jpegs:
            imageio: Any = None
            try:
                import imageio.v2 as imageio
                import imageio_ffmpeg  # noqa: F401  (the encoder binary ships in this wheel)
            except ImportError:
                imageio = None
            if imageio is not None:
                fd, tmp = tempfile.mkstemp(prefix="kinodyn-video-", suffix=".mp4")
                os.close(fd)
                self._tmp = Path(tmp)
                self._writer = imageio.get_writer(tmp, fps=self.fps, macro_block_size=8, quality=7)
        if self._writer is not None:
            self._writer.append_data(frame)
        else:
            from PIL import Image

            buf = BytesIO()
            Image.fromarray(frame).save(buf, format="JPEG", quality=90)
            self._jpegs.append(buf.getvalue())

    @property
    def frames(self) -> int:
        """How many frames were recorded."""
        return self.count

    @property
    def held_frames(self) -> int:
        """How many frames are held in memory (0 while streaming to the MP4 encoder)."""
        return len(self._jpegs)

    def save(self, stem: Path) -> Path:
        """Finish the video and move it to ``stem.mp4`` (or ``stem.gif``); returns the path."""
        if not self.count:
            raise ValueError("no frames were recorded")
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            path = stem.with_suffix(".mp4")
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self._tmp, 0o666 & ~umask)  # type: ignore[arg-type]  # mkstemp made it 0600
            os.replace(self._tmp, path)  # type: ignore[arg-type]
            self._tmp = None
            return path
        from PIL import Image

        path = stem.with_suffix(".gif")
        images = [Image.open(BytesIO(b)) for b in self._jpegs]
        images[0].save(
            path, save_all=True, append_images=images[1:], duration=int(1000 / self.fps), loop=0
        )
        return path

    def discard(self) -> None:
        """Drop an unfinished video (a run that failed before :meth:`save`)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None


def _caption_font() -> Any:
    """The caption's font: matplotlib's DejaVu Sans at 12 px (PIL's default bitmap font
    squeezed the spaces: "t= 3.52 s goal 4of6"), or that default where it cannot be read."""
    global _FONT
    if _FONT is None:
        from PIL import ImageFont

        try:
            import matplotlib

            path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
            _FONT = ImageFont.truetype(str(path), 12)
        except (ImportError, OSError):
            _FONT = ImageFont.load_default()
    return _FONT


_FONT: Any = None
