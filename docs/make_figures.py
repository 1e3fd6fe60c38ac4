"""Copy the documentation figures out of a finished ``kinodyn run all``.

    kinodyn run all --out runs && python docs/make_figures.py runs

Every figure in docs/figures/ comes from this command; nothing is drawn by hand.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

FIGURES = {
    "ik/figures/ik_reachable_goal2.png": "ik_reachable.png",
    "ik/figures/ik_unreachable_goal1.png": "ik_unreachable.png",
    "joint-space/figures/joint_positions.png": "joint_space_joint_positions.png",
    "joint-space/figures/ee_positions.png": "joint_space_ee_positions.png",
    "joint-space/figures/hand_path.png": "joint_space_hand_path.png",
    "resolved-rate/figures/ee_positions.png": "resolved_rate_ee_positions.png",
    "resolved-rate/figures/hand_path.png": "resolved_rate_hand_path.png",
    "resolved-rate-nullspace/figures/joint_positions.png": "resolved_rate_nullspace_joint_positions.png",
    "impedance/figures/ee_positions.png": "impedance_ee_positions.png",
    "impedance-no-damping/figures/joint_positions.png": "impedance_no_damping_joint_positions.png",
    "impedance-push/figures/push_deflection.png": "push_deflection.png",
}


def main(runs: Path) -> None:
    out = Path(__file__).resolve().parent / "figures"
    out.mkdir(exist_ok=True)
    for src, dst in FIGURES.items():
        shutil.copyfile(runs / src, out / dst)
        print(out / dst)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs"))
