"""``replay.html``: a run you can watch — a self-contained 3D page built from a run folder.

The page draws the arm (the URDF's collision meshes: STL files and boxes, cylinders, spheres),
the goal markers, the desired hand path and the actual hand trail up to the current time, with
a play / pause button, a time scrubber, the current time and goal, and the playback speed. For
an ik study run, the scrubber steps through the goals and shows each goal's two solutions
overlaid — without (blue) and with (orange) the nullspace posture term.

It is built on meshcat's viewer (the WebGL viewer Pinocchio's ``MeshcatVisualizer`` drives;
its ``main.min.js`` bundles three.js): the bundle, the meshes and the decimated trace are
embedded, so the page works from ``file://`` with no network. The URL hash ``#t=12.5`` opens
it paused at a time (``#goal=3`` for the ik study), which is how the tests take screenshots.
"""

from __future__ import annotations

import base64
import json
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from .._json import script_json
from ..errors import BackendError, InvalidInputError

#: Frames per simulated second kept in the page (the trace is decimated to this).
REPLAY_FPS = 30
#: Colours (Okabe-Ito) of the arm(s): the run's arm; the ik study's plain / nullspace solutions.
ARM_COLORS = ("#E6E6E6", "#0072B2", "#E69F00")


def _viewer_js() -> str:
    import importlib.util

    spec = importlib.util.find_spec("meshcat")  # its files only: importing it starts zmq
    if spec is None or not spec.submodule_search_locations:
        raise BackendError("replay.html needs meshcat's viewer: pip install meshcat")
    path = Path(list(spec.submodule_search_locations)[0]) / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise BackendError(f"meshcat's viewer bundle is missing: {path}")
    return path.read_text(encoding="utf-8")


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def _read_stl(path: Path) -> np.ndarray:
    """Triangles of an STL file (binary or ASCII) [file units], (n, 3, 3)."""
    data = path.read_bytes()
    if len(data) >= 84:
        n = int(np.frombuffer(data, "<u4", 1, 80)[0])
        if 84 + 50 * n == len(data):
            rec = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                ("a", "<u2")]), n, 84)  # fmt: skip
            return rec["v"].astype(np.float64)
    text = data.decode("ascii", errors="replace")
    verts = [[float(x) for x in line.split()[1:4]] for line in text.splitlines()
             if line.strip().startswith("vertex")]  # fmt: skip
    if not verts or len(verts) % 3:
        raise InvalidInputError(f"{path}: not a readable STL mesh")
    return np.array(verts).reshape(-1, 3, 3)


def _shape(obj: Any) -> dict[str, Any] | None:
    """A geometry object as the page draws it: triangles (from STL), or a primitive."""
    geom = obj.geometry
    kind = type(geom).__name__
    scale = np.asarray(obj.meshScale, dtype=float)
    if kind.startswith("BVHModel") or obj.meshPath.lower().endswith(".stl"):
        path = Path(obj.meshPath)
        if path.suffix.lower() != ".stl" or not path.is_file():
            stl = path.with_suffix(".stl")
            if not stl.is_file():
                return None  # a mesh format the page cannot read
            path = stl
        tris = _read_stl(path) * scale
        return {"mesh": _b64(tris.reshape(-1))}
    if kind == "Box":
        return {"box": (2.0 * np.asarray(geom.halfSide)).tolist()}
    if kind == "Cylinder":
        return {"cylinder": [float(geom.radius), 2.0 * float(geom.halfLength)]}
    if kind == "Sphere":
        return {"sphere": float(geom.radius)}
    if kind == "Capsule":
        return {
            "cylinder": [float(geom.radius), 2.0 * float(geom.halfLength) + 2 * float(geom.radius)]
        }
    return None


class _Arm:
    """The URDF's full model and collision geometry, posed from the arm joints of a trace."""

    def __init__(self, urdf: Path, joint_names: list[str], locked: dict[str, float]) -> None:
        import pinocchio as pin

        from ..model.robot import find_share_dir

        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(urdf))
        try:
            self.geom = pin.buildGeomFromUrdf(
                self.model,
                str(urdf),
                pin.GeometryType.COLLISION,
                package_dirs=[str(find_share_dir())],
            )
        except Exception as exc:
            raise BackendError(f"Pinocchio could not load the meshes of {urdf}: {exc}") from exc
        self.data = self.model.createData()
        self.gdata = pin.GeometryData(self.geom)
        self.q = pin.neutral(self.model)
        for name, value in locked.items():
            if self.model.existJointName(name):
                self.q[self.model.joints[self.model.getJointId(name)].idx_q] = value
        self.idx = [self.model.joints[self.model.getJointId(n)].idx_q for n in joint_names]
        self.shapes = [_shape(o) for o in self.geom.geometryObjects]

    def poses(self, q_arm: np.ndarray) -> np.ndarray:
        """Per frame and drawn object, position and xyzw quaternion, (F, G, 7)."""
        from ..model.rotations import matrix_to_quaternion

        keep = [i for i, s in enumerate(self.shapes) if s is not None]
        out = np.empty((len(q_arm), len(keep), 7))
        R = np.empty((len(q_arm), len(keep), 3, 3))
        q = self.q.copy()
        for f, qa in enumerate(q_arm):
            q[self.idx] = qa
            self.pin.forwardKinematics(self.model, self.data, q)
            self.pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata)
            for j, i in enumerate(keep):
                M = self.gdata.oMg[i]
                out[f, j, :3] = M.translation
                R[f, j] = M.rotation
        out[..., 3:] = matrix_to_quaternion(R)
        return out

    def objects(self) -> list[dict[str, Any]]:
        return [
            s | {"name": self.geom.geometryObjects[i].name} for i, s in enumerate(self.shapes) if s
        ]


def _run_config(run_dir: Path) -> dict[str, Any]:
    try:
        return dict(json.loads((run_dir / "config.json").read_text()))
    except (OSError, ValueError, TypeError):
        raise InvalidInputError(f"{run_dir}: not a run folder (no readable config.json)") from None


def _robot_of(config: dict[str, Any], meta: dict[str, Any] | None = None) -> Any:
    from ..model.robot import RobotModel

    r = config.get("robot", {})
    if meta and meta.get("urdf"):
        return RobotModel(
            meta["urdf"], arm_joints=meta.get("joint_names"), ee_frame=meta.get("ee_frame")
        )
    return RobotModel(r.get("urdf") or None, ee_frame=r.get("ee_frame") or None)


def write_replay(
    run_dir: str | Path,
    path: str | Path | None = None,
    *,
    fps: int = REPLAY_FPS,
    trace: Any = None,
) -> Path:
    """Write ``replay.html`` for a tracking run or an ik study run and return its path
    (``trace``: the run's trace when the caller holds it, else it is read from the folder).

    Raises:
        InvalidInputError: not a run folder, or a kind the replay does not show.
        BackendError: meshcat's viewer or the URDF's meshes cannot be loaded.
    """
    run_dir = Path(run_dir)
    path = Path(path) if path is not None else run_dir / "replay.html"
    config = _run_config(run_dir)
    kind = config.get("kind")
    if kind == "ik":
        try:
            scene = _ik_scene(run_dir, config)
        except (KeyError, TypeError, ValueError, IndexError) as exc:  # a malformed table.json
            raise InvalidInputError(
                f"{run_dir}: its table.json is malformed ({type(exc).__name__}: {str(exc)[:80]})"
            ) from None
    elif trace is not None or (run_dir / "trace.npz").is_file():
        scene = _trace_scene(run_dir, fps, trace)  # load_trace checks the trace's shapes
    else:
        raise InvalidInputError(
            f"{run_dir}: a replay needs a tracking run's trace.npz or an ik run"
        )
    # every text of the run (its name, a config's name) reaches the page escaped: as HTML in
    # the title, as script-safe JSON in the scene (a received run folder must not run script)
    html = _PAGE.replace("/*SCENE*/", script_json(scene)).replace("/*VIEWER*/", _viewer_js())
    html = html.replace("<!--TITLE-->", escape(str(scene["title"])))
    from .rundir import write_text_atomic

    write_text_atomic(path, html)  # no half page, and no hidden leftover, if stopped midway
    return path


def _trace_scene(run_dir: Path, fps: int, trace: Any = None) -> dict[str, Any]:
    from ..loop.trace import load_trace

    trace = load_trace(run_dir) if trace is None else trace
    meta = trace.meta
    robot = _robot_of(meta.get("config", {}), meta)
    arm = _Arm(robot.urdf_path, list(robot.joint_names), robot.locked_positions)
    t = trace.t
    if len(t) == 0:
        raise InvalidInputError(f"{run_dir}: the trace has no ticks")
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    step = max(1, int(round(1.0 / (fps * dt))))
    pick = np.arange(0, len(t), step)
    if pick[-1] != len(t) - 1:
        pick = np.append(pick, len(t) - 1)
    for name in ("q", "x", "x_d"):  # a run's own trace stops before a non-finite state
        if not np.isfinite(trace.arrays[name]).all():
            raise InvalidInputError(f"{run_dir}: the trace's {name!r} is not finite everywhere: "
                                    "not a run kinodyn wrote, nothing to replay")  # fmt: skip
    goals = meta.get("goals", [])
    try:
        finite = np.isfinite(np.asarray(goals, dtype=float).reshape(-1, 3)).all()
    except (TypeError, ValueError):
        finite = False
    if not finite:
        raise InvalidInputError(f"{run_dir}: the trace's goals are not [x, y, z] numbers: "
                                f"{str(goals)[:80]}")  # fmt: skip
    poses = arm.poses(trace.q[pick])
    return {
        "title": f"{meta.get('experiment', run_dir.name)}: replay",
        "kind": "tracking",
        "objects": arm.objects(),
        "arms": [{"color": ARM_COLORS[0], "poses": _b64(poses.reshape(-1)), "label": "arm"}],
        "t": t[pick].round(6).tolist(),
        "hand": _b64(trace.x[pick].reshape(-1)),
        "hand_desired": _b64(trace.x_d[pick].reshape(-1)),
        "goals": meta.get("goals", []),
        "goal_numbers": meta.get("goal_numbers", list(range(1, len(meta.get("goals", [])) + 1))),
        "switch_times": meta.get("switch_times", []),
        "complete": bool(meta.get("complete", False)),
    }


def _ik_scene(run_dir: Path, config: dict[str, Any]) -> dict[str, Any]:
    try:
        rows = json.loads((run_dir / "table.json").read_text())
        metrics = json.loads((run_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        raise InvalidInputError(f"{run_dir}: an ik run without a readable table.json") from None
    robot = _robot_of(config, metrics.get("meta"))
    arm = _Arm(robot.urdf_path, list(robot.joint_names), robot.locked_positions)
    plain = [r for r in rows if r["variant"] == "plain"]
    null = {r["goal"]: r for r in rows if r["variant"] == "nullspace"}
    goals = [[r["x"], r["y"], r["z"]] for r in plain]
    arms = []
    for label, pick, color in (("without nullspace", plain, ARM_COLORS[1]),
                               ("with nullspace", [null[r["goal"]] for r in plain], ARM_COLORS[2])):  # fmt: skip
        q = np.array([r["q"] for r in pick], dtype=float)
        arms.append({"color": color, "poses": _b64(arm.poses(q).reshape(-1)), "label": label})
    info = [
        f"goal {r['goal']}: {'reached' if r['converged'] else 'NOT reachable'}; ‖q − θ̄‖ "
        f"{r['rest_distance_rad']:.2f} rad without, {null[r['goal']]['rest_distance_rad']:.2f} "
        "rad with the nullspace term"
        for r in plain
    ]
    return {
        "title": f"{config.get('name', run_dir.name)}: IK solutions per goal",
        "kind": "ik",
        "objects": arm.objects(),
        "arms": arms,
        "t": list(range(len(plain))),
        "goals": goals,
        "goal_numbers": [r["goal"] for r in plain],
        "info": info,
    }


_PAGE = r"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title><!--TITLE--></title>
<style>
html,body{margin:0;height:100%;overflow:hidden;font-family:system-ui,sans-serif}
#view{position:absolute;top:0;left:0;right:0;bottom:56px}
#bar{position:absolute;left:0;right:0;bottom:0;height:56px;display:flex;align-items:center;
 gap:12px;padding:0 14px;background:#f4f4f4;border-top:1px solid #ccc;font-size:14px}
#scrub{flex:1}
#title{position:absolute;top:8px;left:12px;font-size:15px;color:#111;background:#ffffffcc;
 padding:4px 8px;border-radius:4px;pointer-events:none}
#legend{position:absolute;top:40px;left:12px;font-size:12px;background:#ffffffcc;padding:4px 8px;
 border-radius:4px;pointer-events:none;line-height:1.5}
.sw{display:inline-block;width:22px;height:4px;vertical-align:middle;margin-right:6px}
button,select{font-size:14px}
</style></head><body>
<div id="view"></div>
<div id="title"><!--TITLE--></div>
<div id="legend"></div>
<div id="bar"><button id="play" title="play / pause (space)">▶ play</button>
<input id="scrub" type="range" min="0" value="0" step="1" aria-label="time">
<span id="clock"></span>
<label>speed <select id="speed"><option>0.25</option><option>0.5</option>
<option selected>1</option><option>2</option><option>4</option></select></label></div>
<script>/*VIEWER*/</script>
<script>
"use strict";
const S = /*SCENE*/;
const THREE = MeshCat.THREE;
function f32(b64) { const s = atob(b64), u = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
  return new Float32Array(u.buffer); }
const viewer = new MeshCat.Viewer(document.getElementById("view"));
viewer.gui.close();
// a camera framing an arm standing at the origin (meshcat's camera node has y up: [x, z, -y])
viewer.set_property(["Cameras", "default", "rotated", "<object>"], "position", [1.25, 0.85, 1.05]);
viewer.controls.target.set(0.3, 0.35, 0.0);
viewer.controls.update();
const nFrames = S.t.length, G = S.objects.length;
function shapeGeometry(o) {
  if (o.mesh) { const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(f32(o.mesh), 3));
    g.computeVertexNormals(); return g; }
  if (o.box) return new THREE.BoxGeometry(o.box[0], o.box[1], o.box[2]);
  if (o.cylinder) { const g = new THREE.CylinderGeometry(o.cylinder[0], o.cylinder[0], o.cylinder[1], 24);
    g.rotateX(Math.PI / 2); return g; }  // URDF cylinders lie along z
  return new THREE.SphereGeometry(o.sphere, 16, 12);
}
const geometries = S.objects.map(shapeGeometry);
const arms = S.arms.map((a, k) => {
  const poses = f32(a.poses);
  const mat = new THREE.MeshLambertMaterial({color: a.color, transparent: S.arms.length > 1,
                                             opacity: S.arms.length > 1 ? 0.75 : 1.0});
  const meshes = geometries.map((g, j) => { const m = new THREE.Mesh(g, mat);
    m.matrixAutoUpdate = false; viewer.set_object(["arm" + k, S.objects[j].name], m); return m; });
  return {poses, meshes, label: a.label, color: a.color};
});
function line(points, color, dashed) {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(points, 3));
  const m = dashed ? new THREE.LineDashedMaterial({color, dashSize: 0.01, gapSize: 0.008})
                   : new THREE.LineBasicMaterial({color});
  const l = new THREE.Line(g, m); if (dashed) l.computeLineDistances(); return l;
}
let trail = null;
if (S.hand) {
  viewer.set_object(["paths", "desired"], line(f32(S.hand_desired), 0x000000, true));
  trail = line(f32(S.hand), 0xD55E00, false);
  viewer.set_object(["paths", "actual"], trail);
}
const goalMeshes = S.goals.map((p, i) => {
  const m = new THREE.Mesh(new THREE.SphereGeometry(0.018, 20, 14),
                           new THREE.MeshLambertMaterial({color: 0x009E73}));
  m.position.set(p[0], p[1], p[2]); viewer.set_object(["goals", "goal " + S.goal_numbers[i]], m);
  return m;
});
function markGoal(k) {  // the current goal: larger, in reddish purple
  goalMeshes.forEach((m, i) => { m.material.color.set(i === k ? 0xCC79A7 : 0x009E73);
    m.scale.setScalar(i === k ? 1.6 : 1.0); });
}
const legend = document.getElementById("legend");
S.arms.forEach((a, i) => {  // built from text nodes: a label is never read as markup
  const sw = document.createElement("span");
  sw.className = "sw"; sw.style.background = a.color; sw.style.height = "10px";
  if (i) legend.appendChild(document.createElement("br"));
  legend.append(sw, document.createTextNode(a.label));
})
  + (S.hand ? '<br><span class="sw" style="background:#D55E00"></span>actual hand path'
     + '<br><span class="sw" style="background:repeating-linear-gradient(90deg,#000 0 5px,transparent 5px 9px)"></span>desired hand path' : "")
  + '<br><span class="sw" style="background:#009E73;height:10px;width:10px;border-radius:5px"></span>goals'
  + '<br><span class="sw" style="background:#CC79A7;height:10px;width:10px;border-radius:5px"></span>the current goal';
const scrub = document.getElementById("scrub"), clock = document.getElementById("clock");
scrub.max = String(nFrames - 1);
const replay = {frame: 0, playing: false, speed: 1.0, frames: nFrames,
  // where object j of arm k is drawn now (world, metres): for the tests and the console
  position(k, j) { return arms[k].meshes[j].matrix.elements.slice(12, 15); }};
window.replay = replay;
const m4 = new THREE.Matrix4(), qq = new THREE.Quaternion(), pp = new THREE.Vector3(), one = new THREE.Vector3(1, 1, 1);
function goalAt(t) {
  if (!S.switch_times) return 0;
  let k = 0; for (let i = 0; i < S.switch_times.length; i++) if (t >= S.switch_times[i] - 1e-9) k = i;
  return k;
}
function show(f) {
  f = Math.max(0, Math.min(nFrames - 1, Math.round(f))); replay.frame = f; scrub.value = String(f);
  for (const a of arms) a.meshes.forEach((m, j) => { const o = (f * G + j) * 7;
    pp.set(a.poses[o], a.poses[o + 1], a.poses[o + 2]);
    qq.set(a.poses[o + 3], a.poses[o + 4], a.poses[o + 5], a.poses[o + 6]);
    m.matrix.compose(pp, qq, one); m.matrixWorldNeedsUpdate = true; });
  if (trail) trail.geometry.setDrawRange(0, f + 1);
  if (S.kind === "ik") { clock.textContent = S.info[f]; markGoal(f); }
  else { const t = S.t[f], k = goalAt(t); markGoal(k);
    clock.textContent = `t = ${t.toFixed(2)} s / ${S.t[nFrames - 1].toFixed(2)} s · goal ${S.goal_numbers[k]} (${k + 1} of ${S.goals.length})`
      + (S.complete ? "" : " · incomplete run"); }
  viewer.set_dirty();
}
const playBtn = document.getElementById("play");
function setPlaying(on) { replay.playing = on; playBtn.textContent = on ? "⏸ pause" : "▶ play"; last = null; }
let last = null, tPlay = 0;
function tick(now) {
  if (replay.playing) {
    if (last !== null) {
      if (S.kind === "ik") { tPlay += (now - last) / 1000 * replay.speed; if (tPlay >= 1.5) { tPlay = 0; show(replay.frame + 1 >= nFrames ? 0 : replay.frame + 1); } }
      else { const t = S.t[replay.frame] + (now - last) / 1000 * replay.speed;
        let f = replay.frame; while (f + 1 < nFrames && S.t[f + 1] <= t) f++;
        show(f); if (f === nFrames - 1) setPlaying(false); }
    }
    last = now;
  }
  requestAnimationFrame(tick);
}
playBtn.onclick = () => { if (!replay.playing && replay.frame === nFrames - 1 && S.kind !== "ik") show(0); setPlaying(!replay.playing); };
scrub.oninput = () => { setPlaying(false); show(Number(scrub.value)); };
document.getElementById("speed").onchange = e => { replay.speed = Number(e.target.value); };
document.addEventListener("keydown", e => { if (e.code === "Space") { e.preventDefault(); playBtn.onclick(); } });
const hash = new URLSearchParams(location.hash.slice(1));
if (hash.has("t")) { const t = Number(hash.get("t")); let f = 0; while (f + 1 < nFrames && S.t[f + 1] <= t) f++; show(f); }
else if (hash.has("goal")) show(S.goal_numbers.indexOf(Number(hash.get("goal"))));
else show(0);
replay.ready = true;
requestAnimationFrame(tick);
</script></body></html>
"""
