"""Hand-made mutation test of the compiled code mutmut cannot mutate (numba kernels): each
mutation is applied to a copy of the package and ``tests/test_compiled_loop.py`` (and the chain's
dynamics test) run against it; a mutation no test fails on survives.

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
    (
        "kinodyn/control/impedance.py",
        "(p_d[i, c] - p[c])",
        "(p[c] - p_d[i, c])",
        "impedance: stiffness sign",
    ),
    (
        "kinodyn/control/impedance.py",
        "- dn * dq[k]",
        "+ dn * dq[k]",
        "impedance: posture damping sign",
    ),
    (
        "kinodyn/control/impedance.py",
        "if gravity != 0.0 else t",
        "if gravity == 0.0 else t",
        "impedance: gravity flag",
    ),
    (
        "kinodyn/control/resolved_rate.py",
        "(p_d[i, r] - p[r]) + dp_d[i, r]",
        "(p_d[i, r] - p[r]) - dp_d[i, r]",
        "resolved-rate: feedforward sign",
    ),
    (
        "kinodyn/control/resolved_rate.py",
        "dq_des[k] += u[k] - (",
        "dq_des[k] += u[k] + (",
        "resolved-rate: projector sign",
    ),
    (
        "kinodyn/control/joint_space.py",
        "gains[n + k] * (dq_d[i, k] - dq[k])",
        "gains[k] * (dq_d[i, k] - dq[k])",
        "joint-space: K_d read as K_p",
    ),
    (
        "kinodyn/control/joint_space.py",
        "if gains[2 * n] != 0.0:",
        "if gains[2 * n] == 0.0:",
        "joint-space: feedforward flag",
    ),
    (
        "kinodyn/control/pose_impedance.py",
        "gains[36 + 6 * r + c] * de[c]",
        "gains[37 + 6 * r + c] * de[c]",
        "pose impedance: D shifted",
    ),
    (
        "kinodyn/control/pose_impedance.py",
        "gains[75] != 0.0",
        "gains[76] != 0.0",
        "pose impedance: error kind read from the Coriolis flag",
    ),
    ("kinodyn/control/osc.py", "a[r] = s - bias[r]", "a[r] = s + bias[r]", "osc: J̇q̇ sign"),
    (
        "kinodyn/control/osc.py",
        "e[3 + r] = -eo[r]",
        "e[3 + r] = eo[r]",
        "osc: orientation error sign",
    ),
    (
        "kinodyn/control/terms.py",
        "tau[k] += tau0[k] - s",
        "tau[k] += tau0[k] + s",
        "terms: projected posture",
    ),
    (
        "kinodyn/control/terms.py",
        "- (qa[2] * qd[0] - qa[0] * qd[2])",
        "- (qa[0] * qd[2] - qa[2] * qd[0])",
        "terms: quaternion error cross product",
    ),
    (
        "kinodyn/model/chain.py",
        "+ (wy * Iwz - wz * Iwy)",
        "+ (wz * Iwy - wy * Iwz)",
        "rnea: gyroscopic term sign",
    ),
    (
        "kinodyn/model/chain.py",
        "Ny += dz * f0 - dx * f2",
        "Ny += dz * f0 + dx * f2",
        "rnea: outer bodies' moment moved to the joint",
    ),
    (
        "kinodyn/model/chain.py",
        "Iey = I_B[1, 0] * ex + I_B[1, 1] * ey + I_B[1, 2] * ez",
        "Iey = I_B[1, 0] * ex + I_B[1, 1] * ey + I_B[2, 2] * ez",
        "rnea: body inertia entry",
    ),
    (
        "kinodyn/loop/compiled.py",
        "frozenset(KERNELS) - {osc_torque}",
        "frozenset(KERNELS) - {osc_torque, impedance_torque}",
        "loop: G not computed for a kernel that reads it",
    ),
    (
        "kinodyn/control/osc.py",
        "t += XT[r, k] * tau0[k]",
        "t += XT[r, k] * ddq0[k]",
        "osc: posture projected with q̈₀ instead of M q̈₀",
    ),
    (
        "kinodyn/model/chain.py",
        "out[r] = a[r] + t1[r] + t3[r]",
        "out[r] = a[r] + t1[r]",
        "J̇q̇: centripetal term dropped",
    ),
    (
        "kinodyn/model/chain.py",
        "bias[r] += g_W[r]",
        "bias[r] -= g_W[r]",
        "one-pass J̇q̇: gravity shift sign",
    ),
    (
        "kinodyn/model/chain.py",
        "IC[r, k] = IO[r, k] - m * (",
        "IC[r, k] = IO[r, k] + m * (",
        "M(q): parallel-axis sign",
    ),
    (
        "kinodyn/model/chain.py",
        "m0 = nj[0] + e1 * f[2] - e2 * f[1]",
        "m0 = nj[0] - e1 * f[2] - e2 * f[1]",
        "M(q): moment arm",
    ),
    (
        "kinodyn/loop/compiled.py",
        "min(max(tau[k] - last[k], -rate_step), rate_step)",
        "min(max(tau[k] - last[k], -rate_step), 2 * rate_step)",
        "loop: controller rate limit",
    ),
    (
        "kinodyn/loop/compiled.py",
        "out_cmd[max(i - delay, 0)]",
        "out_cmd[max(i - delay + 1, 0)]",
        "loop: delay one tick short",
    ),
    (
        "kinodyn/loop/compiled.py",
        "dqm[k] = dq[k] + noise_dq * zdq[k]",
        "dqm[k] = dq[k] + noise_dq * zq[k]",
        "loop: velocity noise reuses the position draw",
    ),
    ("kinodyn/loop/compiled.py", "applied -= f1 /", "applied += f1 /", "loop: friction sign"),
    (
        "kinodyn/loop/compiled.py",
        "tau_engine[k] -= armature[k] * x[k]",
        "tau_engine[k] += armature[k] * x[k]",
        "loop: armature correction sign",
    ),
    (
        "kinodyn/loop/compiled.py",
        "push = pushed and (",
        "push = False and (",
        "loop: external force never applied",
    ),
    (
        "kinodyn/loop/compiled.py",
        "tau_limit[k] = qfrc_constraint[dadr[k]]",
        "tau_limit[k] = 0.0 * qfrc_constraint[dadr[k]]",
        "loop: MuJoCo stop torques dropped",
    ),
    (
        "kinodyn/loop/compiled.py",
        "if noisy:  # the force acts where the hand is",
        "if False:  # the force acts where the hand is",
        "loop: force Jacobian at the measured state",
    ),
]

TESTS = [
    "tests/test_compiled_loop.py",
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
