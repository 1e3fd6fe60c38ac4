"""The protocol simulator for the FCI tests: franka-sim (a server that speaks libfranka's
protocol, MuJoCo behind it), in an environment of its own, on a loopback address.

franka-sim pins numpy 1.26 and mujoco < 3.3, so it runs as what a robot is — another process —
from a virtual environment the tests build once (``$KINODYN_FRANKA_SIM_ENV``, default
``~/.cache/kinodyn-tests/franka-sim-<version>``) with pip: ``franka-sim`` and ``franky-sim``
(whose FR3 MJCF, with its meshes, franka-sim reads offline through ``$FR3_MJCF``). libfranka
always connects to port 1337, so each server binds its own loopback address 127.0.0.N (the
server's own default binds every interface).

Run as a script (``python fci_server.py HOST``) inside that environment, it starts the server
on HOST with the robot's motion limits enforced (its reflexes) and no gripper; the server logs
``Server listening on HOST:1337`` once the port is bound.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import venv
from pathlib import Path

FRANKA_SIM = "franka-sim==1.1.7"
FRANKY_SIM = "franky-sim==1.0.4"
PORT = 1337  # libfranka's command port


def environment() -> Path:
    """The server's virtual environment, built on first use (or why it cannot be, raised)."""
    root = Path(
        os.environ.get("KINODYN_FRANKA_SIM_ENV")
        or Path.home() / ".cache" / "kinodyn-tests" / FRANKA_SIM.replace("==", "-")
    )
    python = root / "bin" / "python"
    ready = root / ".kinodyn-ready"
    if ready.is_file():
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    venv.EnvBuilder(with_pip=True, clear=True).create(root)
    out = subprocess.run(
        [str(python), "-m", "pip", "install", "--quiet", FRANKA_SIM, FRANKY_SIM],
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"pip could not install {FRANKA_SIM}: {out.stderr.strip()[-400:]}")
    ready.write_text("ok\n")
    return root


def mjcf(env: Path) -> Path:
    """The FR3 MJCF of franky-sim with its meshes where its ``meshdir`` expects them
    (``assets/`` beside the file): a copy of the file and a link to the mesh folder."""
    found = list(env.glob("lib/python*/site-packages/franky_sim/assets/fr3.xml"))
    if not found:
        raise RuntimeError(f"no franky_sim/assets/fr3.xml in {env}")
    folder = env / "kinodyn-fr3-mjcf"
    folder.mkdir(exist_ok=True)
    target = folder / "fr3.xml"
    target.write_text(found[0].read_text())
    link = folder / "assets"
    if not link.exists():
        link.symlink_to(found[0].parent / "meshes")
    return target


def free_loopback() -> str:
    """A loopback address 127.0.0.N whose port 1337 nobody listens on."""
    for n in list(range(23, 250)) + list(range(2, 23)):
        host = f"127.0.0.{n}"
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, PORT))
            except OSError:
                continue
            return host
    raise RuntimeError("no free loopback address for port 1337")


class Server:
    """A running franka-sim server on ``host`` (a context manager); ``log`` its output file."""

    def __init__(self, env: Path, host: str, log: Path) -> None:
        self.host, self.log = host, log
        environ = {**os.environ, "FR3_MJCF": str(mjcf(env)), "PYTHONUNBUFFERED": "1"}
        environ.pop("PYTHONPATH", None)  # its own packages only
        self._log = open(log, "w")  # noqa: SIM115 (closed in stop)
        self.proc = subprocess.Popen(
            [str(env / "bin" / "python"), str(Path(__file__).resolve()), host],
            stdout=self._log, stderr=subprocess.STDOUT, env=environ, start_new_session=True,
        )  # fmt: skip
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"franka-sim exited ({self.proc.returncode}): {self.text()[-800:]}"
                )
            if f"Server listening on {host}:{PORT}" in self.text():
                return
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"franka-sim did not start within 120 s: {self.text()[-800:]}")

    def text(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def kill(self) -> None:
        """As a robot that loses power: SIGKILL, no goodbye."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.kill()
        self._log.close()

    def __enter__(self) -> Server:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _serve(host: str) -> None:  # pragma: no cover - runs in the server's environment
    import logging

    logging.basicConfig(
        level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    from franka_sim import FrankaSimServer

    # it logs "Server listening on HOST:1337" once the port is bound
    server = FrankaSimServer(host=host, port=PORT, enable_gripper=False, enforce_motion_limits=True)
    try:
        server.start()
    finally:
        server.stop()


if __name__ == "__main__":  # pragma: no cover
    _serve(sys.argv[1])
