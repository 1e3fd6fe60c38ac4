"""Hand-made mutation test of the compiled code mutmut cannot mutate (numba kernels: the laws,
the torque and signal paths, the chain's dynamics, the compiled loop): each mutation is applied
to a copy of the package and the tests of those (``tests/test_laws.py`` against the oracles,
``tests/test_compiled_loop.py``, ``tests/test_torque_path.py``, the chain's dynamics test) run
against it; a mutation no test fails on survives.

    python tools/mutate_kernels.py            # ~25 s a mutation here (numba recompiles)
    python tools/mutate_kernels.py "loop:"    # only the mutations whose description has this

Prints one line per mutation (killed / SURVIVED) and the totals.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: (file, text, replacement, what it breaks)
MUTATIONS = [
    ("kinodyn/control/impedance.py", "g.P @ (r.p - x.p_WE)", "g.P @ (x.p_WE - r.p)",
     "impedance: stiffness sign"),
    ("kinodyn/control/impedance.py", "- g.D_n * x.dq", "+ g.D_n * x.dq",
     "impedance: posture damping sign"),
    ("kinodyn/control/impedance.py", "if g.gravity_compensation:", "if not g.gravity_compensation:",
     "impedance: gravity flag"),
    ("kinodyn/control/resolved_rate.py", "(r.p - x.p_WE) + r.dp)", "(r.p - x.p_WE) - r.dp)",
     "resolved-rate: feedforward sign"),
    ("kinodyn/model/linalg.py", "N[k, k] += 1.0", "N[k, k] -= 1.0", "nullspace projector"),
    ("kinodyn/control/joint_space.py", "g.kd * (r.dq - x.dq)", "g.kp * (r.dq - x.dq)",
     "joint-space: K_d read as K_p"),
    ("kinodyn/control/joint_space.py", "if g.feedforward:", "if not g.feedforward:",
     "joint-space: feedforward flag"),
    ("kinodyn/control/pose_impedance.py", "- g.D @ de", "+ g.D @ de", "pose impedance: D sign"),
    ("kinodyn/control/pose_impedance.py", "elif g.gravity_compensation:",
     "elif g.coriolis_compensation:", "pose impedance: gravity read from the Coriolis flag"),
    ("kinodyn/control/osc.py", "- x.a_WE_bias[: g.m])", "+ x.a_WE_bias[: g.m])", "osc: J̇q̇ sign"),
    ("kinodyn/control/osc.py", "e[3:] = -orientation_error(", "e[3:] = orientation_error(",
     "osc: orientation error sign"),
    ("kinodyn/control/osc.py", "J.T @ (J_bar.T @ tau0)", "J.T @ (J_bar.T @ ddq0)",
     "osc: posture projected with q̈₀ instead of M q̈₀"),
    ("kinodyn/control/terms.py", "return tau0 - J.T @ (J_pinv.T @ tau0)",
     "return tau0 + J.T @ (J_pinv.T @ tau0)", "terms: projected posture"),
    ("kinodyn/control/terms.py", "- cross3(v, v_d)", "+ cross3(v, v_d)",
     "terms: quaternion error cross product"),
    ("kinodyn/model/chain.py", "+ (wy * Iwz - wz * Iwy)", "+ (wz * Iwy - wy * Iwz)",
     "rnea: gyroscopic term sign"),
    ("kinodyn/model/chain.py", "Ny += dz * f0 - dx * f2", "Ny += dz * f0 + dx * f2",
     "rnea: outer bodies' moment moved to the joint"),
    ("kinodyn/model/chain.py", "Iey = I_B[1, 0] * ex + I_B[1, 1] * ey + I_B[1, 2] * ez",
     "Iey = I_B[1, 0] * ex + I_B[1, 1] * ey + I_B[2, 2] * ez", "rnea: body inertia entry"),
    ("kinodyn/model/chain.py", "out[r] = a[r] + t1[r] + t3[r]", "out[r] = a[r] + t1[r]",
     "J̇q̇: centripetal term dropped"),
    ("kinodyn/model/chain.py", "bias[r] += g_W[r]", "bias[r] -= g_W[r]",
     "one-pass J̇q̇: gravity shift sign"),
    ("kinodyn/model/chain.py", "IC[r, k] = IO[r, k] - m * (", "IC[r, k] = IO[r, k] + m * (",
     "M(q): parallel-axis sign"),
    ("kinodyn/model/chain.py", "m0 = nj[0] + e1 * f[2] - e2 * f[1]",
     "m0 = nj[0] - e1 * f[2] - e2 * f[1]", "M(q): moment arm"),
    ("kinodyn/loop/compiled.py", 'return ("G" in names, "M" in names,',
     'return (False, "M" in names,', "loop: G not computed for a law that reads it"),
    ("kinodyn/model/signals.py", "np.minimum(np.maximum(tau - last, -max_step), max_step)",
     "np.minimum(np.maximum(tau - last, -max_step), 2 * max_step)", "signals: rate limit"),
    ("kinodyn/loop/compiled.py", "out_cmd[max(i - delay, 0)]", "out_cmd[max(i - delay + 1, 0)]",
     "loop: delay one tick short"),
    ("kinodyn/loop/compiled.py", "dqm[:] = measured(dq, noise_dq, z_dq)",
     "dqm[:] = measured(dq, noise_dq, z_q)", "loop: velocity noise reuses the position draw"),
    ("kinodyn/plants/torque_path.py", "tau = tau - friction_torque(dq, phi)",
     "tau = tau + friction_torque(dq, phi)", "torque path: friction sign"),
    ("kinodyn/plants/torque_path.py", "return tau - armature * np.linalg.solve(",
     "return tau + armature * np.linalg.solve(", "torque path: armature correction sign"),
    ("kinodyn/loop/compiled.py", "push = pushed and (", "push = False and (",
     "loop: external force never applied"),
    ("kinodyn/plants/c_api/mujoco.py", "tau_limit[k] = qfrc_constraint[dadr[k]]",
     "tau_limit[k] = 0.0 * qfrc_constraint[dadr[k]]", "MuJoCo step: stop torques dropped"),
    ("kinodyn/loop/compiled.py", "if noisy:  # the force acts where the hand is",
     "if False:  # the force acts where the hand is", "loop: force Jacobian at the measured state"),
]  # fmt: skip

TESTS = [
    "tests/test_laws.py",
    "tests/test_compiled_loop.py",
    "tests/test_torque_path.py",
    "tests/test_kinematic_chain.py::test_compiled_dynamics_equal_pinocchios",
]


def main() -> int:
    chosen = [m for m in MUTATIONS if len(sys.argv) < 2 or sys.argv[1] in m[3]]
    killed = 0
    for path, old, new, what in [("kinodyn/loop/runner.py", "", "", "control")] + chosen:
        with tempfile.TemporaryDirectory(prefix="kinodyn-mutant-") as tmp:
            copy = Path(tmp) / "repo"
            shutil.copytree(
                ROOT,
                copy,
                ignore=shutil.ignore_patterns(".git", "runs*", "mutants", "__pycache__", "site"),
            )
            source = (copy / path).read_text()
            if what != "control" and source.count(old) != 1:
                print(f"?? {what}: the text occurs {source.count(old)} times in {path}")
                return 2
            if what != "control":
                (copy / path).write_text(source.replace(old, new))
            env = dict(os.environ, PYTHONPATH=str(copy), NUMBA_CACHE_DIR=str(Path(tmp) / "cache"))
            out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-n", "0", "-p", "no:cacheprovider", *TESTS],
                                 cwd=copy, env=env, capture_output=True, text=True)  # fmt: skip
            caught = out.returncode != 0
            if what == "control":  # the unmutated copy must pass, or every kill means nothing
                if caught:
                    print("the unmutated copy fails its tests:\n" + out.stdout[-2000:])
                    return 2
                continue
            killed += caught
            print(f"{'killed  ' if caught else 'SURVIVED'} {what}", flush=True)
    print(f"{killed} of {len(chosen)} mutations killed")
    return 0 if killed == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
