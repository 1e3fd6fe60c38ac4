"""kinodyn's own CPU per tick of the default loop — everything but the engine's step — for
every built-in controller on both engines, measured as ``kinodyn bench control`` measures it
(``kinodyn.study.bench.loop_vs_bare_step``: this thread's CPU time, per-tick medians against
bare steps from the run's own states), for the kinodyn that Python imports:

    python tools/loop_overhead.py [--seconds S] [--rounds N]             # this checkout
    PYTHONPATH=OTHER python tools/loop_overhead.py [--seconds S]          # another one

The methodology is always this checkout's ``kinodyn/study/bench.py`` (loaded by path), so that
an older checkout on ``PYTHONPATH`` is measured exactly as this one. Run the two alternately
and compare ``own_cpu_us``; absolute µs move with the host, the two columns of one session
much less.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def _methodology():  # type: ignore[no-untyped-def]
    """This checkout's bench module, its relative imports resolved in the imported kinodyn."""
    import kinodyn.study

    spec = importlib.util.spec_from_file_location(
        "kinodyn.study._bench_methodology", HERE / "kinodyn" / "study" / "bench.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    module.__package__ = kinodyn.study.__name__
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--engines", default="pybullet,mujoco")
    args = parser.parse_args(argv)

    import numpy as np

    import kinodyn
    from kinodyn import control
    from kinodyn.ik.solver import IKSolver
    from kinodyn.loop.plan import Plan
    from kinodyn.model.robot import RobotModel

    bench = _methodology()
    robot = RobotModel()
    goals = np.array([[0.45, 0.25, 0.45], [0.55, -0.2, 0.3]])
    q_goals = IKSolver(robot).solve_batch(goals).q
    result: dict[str, object] = {"kinodyn": str(Path(kinodyn.__file__).parent), "load": bench.machine_load()}
    for engine in args.engines.split(","):
        if engine == "pybullet":
            from kinodyn.plants.pybullet import PyBulletPlant

            plant = PyBulletPlant(joint_damping=0.1)
        else:
            from kinodyn.plants.mujoco import MuJoCoPlant

            plant = MuJoCoPlant(joint_damping=0.1)
        step = bench._bare_step_of(plant)
        for name, cls, space in bench._CONTROLLERS:
            plan = Plan.build(robot, robot.q_ready, q_goals, goals, space=space, time_step=1e-3,
                              segment_duration=args.seconds / 2, hold=0.0)  # fmt: skip
            r = bench.loop_vs_bare_step(plant, getattr(control, cls)(robot), plan, step, args.rounds)
            result[f"{engine}.{name}"] = {k: r[k] for k in ("own_cpu_us", "tick_cpu_us",
                                                           "bare_step_cpu_us", "tick_vs_bare_step")}  # fmt: skip
            print(f"{engine:9} {name:15} own {r['own_cpu_us']:6.1f} µs  tick {r['tick_cpu_us']:6.1f}"
                  f"  bare {r['bare_step_cpu_us']:5.1f}  ticks/bare {r['tick_vs_bare_step']:5.2f}",
                  file=sys.stderr)  # fmt: skip
        plant.close()
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
