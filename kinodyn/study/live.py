"""The live view of ``kinodyn run NAME --gui``: PyBullet's window, paced to real time.

:class:`LiveView` sets the window up for watching (debug panels hidden, a camera framing the
arm, the arm coloured apart from the floor), draws the goals and the desired hand path, and —
called after every tick — draws the actual hand trail and sleeps so that simulated time runs
at ``speed`` times real time.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .._validation import check_scalar

#: Ticks between two points of the drawn hand trail.
TRAIL_EVERY = 10
#: Wall-clock seconds between two trail updates (each drawing call costs ~0.1 s in the window).
TRAIL_FLUSH_S = 0.25


class LiveView:
    """Watch a run in a PyBullet GUI plant.

    Args:
        plant: a :class:`~kinodyn.plants.pybullet.PyBulletPlant` made with ``mode="gui"``.
        plan: the run's :class:`~kinodyn.loop.plan.Plan` (goals and desired hand path).
        speed: simulated seconds per real second (1: real time; 0.25: slow motion).
    """

    def __init__(self, plant: Any, plan: Any, speed: float = 1.0) -> None:
        self.speed = check_scalar("gui speed", speed, low=0.0, low_inclusive=False)
        plant = getattr(plant, "inner", plant)  # the engine under a realistic-Panda wrapper
        self.plant, self.plan = plant, plan
        p = plant.client
        self._p = p
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)  # no debug panels
        for flag in ("COV_ENABLE_SEGMENTATION_MARK_PREVIEW", "COV_ENABLE_DEPTH_BUFFER_PREVIEW",
                     "COV_ENABLE_RGB_BUFFER_PREVIEW"):  # fmt: skip
            p.configureDebugVisualizer(getattr(p, flag), 0)
        centre = 0.5 * (plan.p.min(axis=0) + plan.p.max(axis=0))
        p.resetDebugVisualizerCamera(
            cameraDistance=1.6, cameraYaw=50.0, cameraPitch=-25.0,
            cameraTargetPosition=[0.5 * centre[0], 0.5 * centre[1], 0.4 * max(centre[2], 0.3)],
        )  # fmt: skip
        plant.set_arm_color((0.0, 0.45, 0.70, 1.0))  # blue against the grey floor
        sphere = p.createVisualShape(p.GEOM_SPHERE, radius=0.02, rgbaColor=[0.0, 0.62, 0.45, 1.0])
        for goal in plan.goals:
            p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=sphere, basePosition=list(goal))
        step = max(1, len(plan.p) // 600)
        path = plan.p[::step].tolist()  # the desired path, dark points, in one drawing call
        p.addUserDebugPoints(path, [[0.1, 0.1, 0.1]] * len(path), pointSize=2.0)
        self._trail: list[list[float]] = []
        self._flushed = 0.0
        self._t0: float | None = None

    def __call__(self, i: int, plant: Any) -> None:
        """After tick ``i``: extend the trail and keep pace with the wall clock."""
        if i % TRAIL_EVERY == 0:
            self._trail.append(np.asarray(self.plant.frame_position(), dtype=float).tolist())
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now
        if self._trail and (now - self._flushed > TRAIL_FLUSH_S or i + 1 == len(self.plan.t)):
            colour = [[0.84, 0.37, 0.0]] * len(self._trail)  # the actual trail, orange
            self._p.addUserDebugPoints(self._trail, colour, pointSize=4.0)
            self._trail, self._flushed = [], time.perf_counter()
        ahead = (i + 1) * self.plan_time_step / self.speed - (time.perf_counter() - self._t0)
        if ahead > 0.002:
            time.sleep(ahead)

    @property
    def plan_time_step(self) -> float:
        return float(self.plan.t[1] - self.plan.t[0]) if len(self.plan.t) > 1 else 0.001
