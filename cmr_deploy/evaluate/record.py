"""Rerun recording of sim2sim runs: scene, robot, height map, commands, metrics and latents.

One recording per run or campaign; entity paths (timelines `sim_time` in seconds and `step`, per episode):

    world/terrain                         static: plane, heightfield mesh, boxes (campaigns: one
                                          world/<terrain>_d<difficulty>_s<seed> per terrain run)
    episodes/<i>/bodies/<body>            Transform3D of each body every policy step (world frame)
    episodes/<i>/bodies/<body>/<geom>     static: the geom as a primitive in its body frame
    episodes/<i>/height_map/clean, noisy  Points3D, the 15 x 15 samples (clean grey, noisy orange)
    episodes/<i>/velocity/{vx,vy,yaw}/{command,measured}   Scalars, heading frame
    episodes/<i>/joints/{position,target,torque}           Scalars, one series per driven joint
    episodes/<i>/metrics/{tracking_error,joint_power,action_rate}
    episodes/<i>/latent/values (Scalars, one series per dimension), latent/bars (Boxes2D: a bar chart),
    episodes/<i>/latent/pca (Points2D: PCA fitted on the first steps of the episode)
    events                                TextLog: episode starts, falls, failures
    summary                               TextDocument: summary metrics and provenance

The blueprint has a tab per episode (`EpisodeTab`): a 3D view of that episode's robot, height map
and terrain following the pelvis, velocity and metric plots (one unit each), the latent views.

Per-step data are buffered and sent column-wise (`send_columns`) at the end of each episode; an
interrupted run flushes what it has. `.rrd` files are written to a temporary name and renamed when
the recording closes, so a file at the final path is always complete. The servers behind `--web`: `web`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.fileio import AtomicOutput
from cmr_deploy.evaluate.metrics import step_metrics
from cmr_deploy.evaluate.results import run_row
from cmr_deploy.evaluate.web import LOOPBACK, free_port, serve_web
from cmr_deploy.sim.mjcf import BASE_BODY

PCA_WARMUP = 50  # steps of an episode used to fit its latent PCA
CAMERA_OFFSET = (-2.5, -2.0, 1.6)  # m, world frame: the 3D view's eye relative to the pelvis it follows
TRACK = "camera_target"  # a point at the pelvis origin that the 3D view follows (tracking needs geometry)


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) -> Rerun (x, y, z, w), over the last axis."""
    return np.concatenate([q_wxyz[..., 1:], q_wxyz[..., :1]], axis=-1)


def _color(rgba: np.ndarray) -> np.ndarray:
    return (np.clip(rgba, 0, 1) * 255).astype(np.uint8)


def geom_archetype(m: mujoco.MjModel, g: int, alpha: float | None = None):
    """The Rerun archetype drawing geom `g` in its own frame (None for types without a shape here); `alpha`
    replaces its opacity (a translucent copy: a clip's reference robot)."""
    rgba = m.geom_rgba[g] if alpha is None else np.array([*m.geom_rgba[g][:3], alpha])
    t, size, col = m.geom_type[g], m.geom_size[g], _color(rgba)
    solid = rr.components.FillMode.Solid
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[col], fill_mode=solid)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[col], fill_mode=solid)
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[col], fill_mode=solid)
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:  # MuJoCo: centred, along z; Rerun: starts at the origin
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=[col])
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[col], fill_mode=solid)
    if t == mujoco.mjtGeom.mjGEOM_PLANE:
        ext = size[:2] if size[0] > 0 else (10.0, 10.0)
        return rr.Boxes3D(half_sizes=[[ext[0], ext[1], 0.001]], colors=[col], fill_mode=solid)
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        a, n = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        fa, fn = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        return rr.Mesh3D(
            vertex_positions=m.mesh_vert[a : a + n], triangle_indices=m.mesh_face[fa : fa + fn], albedo_factor=col
        )
    if t == mujoco.mjtGeom.mjGEOM_HFIELD:
        return hfield_mesh(m, g)
    return None


def hfield_mesh(m: mujoco.MjModel, g: int, max_side: int = 161) -> rr.Mesh3D:
    """A heightfield geom as a triangle mesh in the geom's frame (subsampled to max_side^2 vertices)."""
    h = m.geom_dataid[g]
    nr, nc = m.hfield_nrow[h], m.hfield_ncol[h]
    rx, ry, rz, _ = m.hfield_size[h]
    data = m.hfield_data[m.hfield_adr[h] : m.hfield_adr[h] + nr * nc].reshape(nr, nc)
    step = max(1, int(np.ceil(max(nr, nc) / max_side)))
    data = data[::step, ::step]
    r, c = data.shape
    ys, xs = np.linspace(-ry, ry, nr)[::step], np.linspace(-rx, rx, nc)[::step]
    gx, gy = np.meshgrid(xs, ys)
    verts = np.stack([gx.ravel(), gy.ravel(), (data * rz).ravel()], axis=1)
    i = np.arange(r * c).reshape(r, c)
    a, b, cc, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, cc], 1)])
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, albedo_factor=_color(m.geom_rgba[g]))


@dataclass(frozen=True)
class EpisodeTab:
    """One recorded episode as the blueprint shows it: its entity root, its terrain and a tab name."""

    root: str  # episodes/<k>
    label: str  # policy / terrain difficulty / noise / seed and episode
    terrain: str = "world/terrain"


def episode_layout(tab: EpisodeTab) -> rrb.Horizontal:
    """3D view following the pelvis, velocity tracking, metrics (one plot per unit), latent views."""
    ep = tab.root
    whole_episode = rrb.VisibleTimeRange(
        "step", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative(seq=0)
    )
    return rrb.Horizontal(
        rrb.Vertical(
            rrb.Spatial3DView(
                name="robot",
                origin="/",
                contents=[f"{tab.terrain}/**", f"{ep}/bodies/**", f"{ep}/reference/**", f"{ep}/height_map/**"],
                eye_controls=rrb.EyeControls3D(
                    kind=rrb.components.Eye3DKind.Orbital,
                    position=CAMERA_OFFSET,
                    look_target=(0.0, 0.0, 0.7),
                    eye_up=(0.0, 0.0, 1.0),
                    tracking_entity=f"/{ep}/bodies/{BASE_BODY}/{TRACK}",
                ),
            ),
            rrb.TextLogView(name="events", origin="events"),
            row_shares=[4, 1],
        ),
        rrb.Vertical(
            rrb.TimeSeriesView(name="vx (m/s)", origin=f"{ep}/velocity/vx"),
            rrb.TimeSeriesView(name="vy (m/s)", origin=f"{ep}/velocity/vy"),
            rrb.TimeSeriesView(name="yaw rate (rad/s)", origin=f"{ep}/velocity/yaw"),
            rrb.TimeSeriesView(name="tracking error", origin=f"{ep}/metrics/tracking_error"),
            rrb.TimeSeriesView(name="joint power (W)", origin=f"{ep}/metrics/joint_power"),
            rrb.TimeSeriesView(name="action rate", origin=f"{ep}/metrics/action_rate"),
        ),
        rrb.Vertical(
            rrb.Spatial2DView(name="latent (bars, scaled to the episode's max |z|)", origin=f"{ep}/latent/bars"),
            rrb.TimeSeriesView(name="latent dims", origin=f"{ep}/latent/values"),
            rrb.Spatial2DView(
                name="latent PCA (trajectory so far)", origin=f"{ep}/latent/pca", time_ranges=whole_episode
            ),
            rrb.TextDocumentView(name="summary", origin="summary"),
        ),
        column_shares=[3, 2, 2],
        name=tab.label,
    )


def blueprint(tabs: list[EpisodeTab] | None = None) -> rrb.Blueprint:
    """One tab per recorded episode (a single episode: its layout alone)."""
    tabs = tabs or [EpisodeTab("episodes/000", "episode 0")]
    body = episode_layout(tabs[0]) if len(tabs) == 1 else rrb.Tabs(*[episode_layout(t) for t in tabs])
    return rrb.Blueprint(body, collapse_panels=True)


class RerunRecorder:
    """Buffers one episode at a time and sends it column-wise; sinks: .rrd file, spawned viewer, gRPC."""

    def __init__(
        self,
        rrd: str | Path | None = None,
        spawn: bool = False,
        connect: str | None = None,
        web: int | None = None,
        grpc_port: int | None = None,
        bind: str = "127.0.0.1",
        application_id: str = "cmr-deploy",
        recording_id: str | None = None,
        send_blueprint: bool = True,
    ):
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self.final_path = Path(rrd) if rrd else None
        self.tmp_path = None
        self._out = None
        self.web_url = None
        self._server = None
        try:
            if self.final_path:
                self._out = AtomicOutput(self.final_path)
                self.tmp_path = self._out.tmp
                self.rec.save(str(self.tmp_path))
            if spawn:
                self.rec.spawn(connect=True)
            if connect is not None:
                self.rec.connect_grpc(connect) if connect else self.rec.connect_grpc()
            if web is not None:  # Rerun's own servers (its CLI), bound where asked: loopback by default
                self._server, uri = serve_web(web, grpc_port or free_port(), bind)
                self.rec.connect_grpc(uri)
                host = "127.0.0.1" if bind == LOOPBACK else bind
                self.web_url = f"http://{host}:{web}/?url={quote(uri, safe='')}"
        except Exception as e:
            raise CmrError(f"rerun: could not open the recording ({one_line(e, 200)})") from None
        self.tabs: list[EpisodeTab] = []
        self._send_blueprint = send_blueprint
        self._tabs_sent = 0
        if send_blueprint:
            self.rec.send_blueprint(blueprint())
        self._terrains: set[str] = set()
        self._ep = None

    # ------------------------------------------------------------------ scene
    def log_terrain(self, env, path: str = "world/terrain") -> None:
        """World-body geoms (terrain) once per `path`, static."""
        if path in self._terrains:
            return
        self._terrains.add(path)
        m = env.model
        world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
        boxes = [g for g in world if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        if boxes:  # all terrain boxes as one batch
            self.rec.log(
                f"{path}/boxes",
                rr.Boxes3D(
                    centers=m.geom_pos[boxes],
                    half_sizes=m.geom_size[boxes],
                    colors=_color(m.geom_rgba[boxes]),
                    fill_mode=rr.components.FillMode.Solid,
                ),
                static=True,
            )
        for g in world:
            if g in boxes:
                continue
            self._log_geom(f"{path}/{m.geom(g).name or f'geom{g}'}", m, g)

    def _log_robot(self, env, root: str, alpha: float | None = None) -> None:
        m = env.model
        self.rec.log(f"{root}/bodies/{BASE_BODY}/{TRACK}", rr.Points3D([[0.0, 0.0, 0.0]], radii=[0.001]), static=True)
        for g in range(m.ngeom):
            b = m.geom_bodyid[g]
            if b == 0:
                continue
            self._log_geom(f"{root}/bodies/{m.body(b).name}/{m.geom(g).name or f'geom{g}'}", m, g, alpha)

    def _log_geom(self, path: str, m: mujoco.MjModel, g: int, alpha: float | None = None) -> None:
        """Geom `g`, static, at its pose in its body's frame (types without a shape are skipped)."""
        arch = geom_archetype(m, g, alpha)
        if arch is not None:
            self.rec.log(path, rr.Transform3D(translation=m.geom_pos[g], quaternion=_xyzw(m.geom_quat[g])), static=True)
            self.rec.log(path, arch, static=True)

    # ------------------------------------------------------------------ a motion clip's episodes
    def clip_episode(self, index: int, env, label: str, poses: dict[str, np.ndarray], scalars: dict[str, np.ndarray],
                     ghost_alpha: float = 0.35) -> None:
        """A clip's episode at once (evaluate.record_clip): `poses` root -> (T, nbody, 7) body poses (x y z,
        w x y z) for the robot (root "") and its reference ("reference", drawn translucent); `scalars`
        name -> (T,) per-step figures under metrics/; a tab named `label`."""
        root = f"episodes/{index:03d}"
        self.log_terrain(env)
        self._add_tab(EpisodeTab(root, label, "world/terrain"))
        m, send = env.model, self.rec.send_columns
        n = len(next(iter(scalars.values())))
        self.rec.set_time("step", sequence=0)
        self.rec.set_time("sim_time", duration=0.0)
        self.rec.log("events", rr.TextLog(f"{label} starts", level="INFO"))
        idx = [rr.TimeColumn("step", sequence=np.arange(n)),
               rr.TimeColumn("sim_time", duration=np.arange(n) * env.dt)]
        for sub, pose in poses.items():
            at = f"{root}/{sub}" if sub else root
            self._log_robot(env, at, ghost_alpha if sub else None)
            for b in range(1, m.nbody):
                send(f"{at}/bodies/{m.body(b).name}", indexes=idx,
                     columns=rr.Transform3D.columns(translation=pose[:n, b, :3], quaternion=_xyzw(pose[:n, b, 3:])))
        for k, v in scalars.items():
            send(f"{root}/metrics/{k}", indexes=idx, columns=rr.Scalars.columns(scalars=v))
        self.rec.set_time("step", sequence=max(n - 1, 0))  # the step timeline is the recording's own
        self.rec.set_time("sim_time", duration=max(n - 1, 0) * env.dt)
        self.rec.log("events", rr.TextLog(f"{label} ends after {n} steps (its reference beside it)", level="INFO"))

    # ------------------------------------------------------------------ episodes
    def begin_episode(
        self, index: int, env, n_steps: int, latent_dim: int = 0, label: str | None = None, terrain: str | None = None
    ) -> None:
        """Start buffering episode `index` (entity root episodes/<index>), shown in the blueprint as
        a tab named `label`, over the terrain logged at world/<terrain> (default world/terrain)."""
        tpath = f"world/{terrain}" if terrain else "world/terrain"
        self.log_terrain(env, tpath)
        root = f"episodes/{index:03d}"
        self._add_tab(EpisodeTab(root, label or f"episode {index}", tpath))
        self._log_robot(env, root)
        nb, n = env.model.nbody, env.n_joints
        T = n_steps
        self._ep = {
            "root": root,
            "n": 0,
            "xpos": np.zeros((T, nb, 3)),
            "xquat": np.zeros((T, nb, 4)),
            "q": np.zeros((T, n)),
            "target": np.zeros((T, n)),
            "scan_clean": None,
            "scan_noisy": None,
            "latent": np.zeros((T, latent_dim)) if latent_dim else None,
        }
        if env.scanner is not None:
            self._ep["scan_clean"] = np.zeros((T, env.scanner.local.shape[1], 3), np.float32)
            self._ep["scan_noisy"] = np.zeros_like(self._ep["scan_clean"])
        self.rec.set_time("step", sequence=0)
        self.rec.set_time("sim_time", duration=0.0)
        self.rec.log("events", rr.TextLog(f"{self.tabs[-1].label} starts", level="INFO"))

    def step(self, env, latent: np.ndarray | None) -> None:
        """Buffer what the metrics record does not hold: body poses, joints, scans, latent (of the
        env's first instance: recording runs one episode at a time)."""
        e, i = self._ep, self._ep["n"]
        d = env.data
        e["xpos"][i] = d.xpos
        e["xquat"][i] = d.xquat
        e["q"][i] = d.qpos[env.robot.qpos_idx]
        e["target"][i] = env.joint_targets()[0]
        if e["scan_clean"] is not None and env.scan_clean is not None:
            pts = env.scanner.last_points[0].T
            e["scan_clean"][i, :, :2] = pts
            e["scan_clean"][i, :, 2] = env.scan_clean[0].ravel()
            e["scan_noisy"][i, :, :2] = pts
            e["scan_noisy"][i, :, 2] = env.scan_noisy[0].ravel()
        if e["latent"] is not None and latent is not None:
            e["latent"][i] = latent
        e["n"] = i + 1

    def end_episode(self, index: int, env, result, record) -> None:
        """Send the buffered episode; `record` (the metrics EpisodeRecord) gives commands, measured
        velocity, torques and the per-step metrics."""
        e = self._ep
        if e is None:
            return
        self._ep = None
        n = e["n"]
        if n:
            self._send(e, env, record, n)
        self.rec.set_time("step", sequence=max(n - 1, 0))
        self.rec.set_time("sim_time", duration=max(n - 1, 0) * env.dt)
        label = self.tabs[-1].label
        if result is not None and result.failure:
            self.rec.log("events", rr.TextLog(f"{label}: {result.failure}", level="WARN"))
        self.rec.log("events", rr.TextLog(f"{label} ends after {n} steps", level="INFO"))

    def _send(self, e: dict, env, record, n: int) -> None:
        root, dt = e["root"], env.dt
        idx = [rr.TimeColumn("step", sequence=np.arange(n)), rr.TimeColumn("sim_time", duration=np.arange(n) * dt)]
        send = self.rec.send_columns
        m = env.model
        for b in range(1, m.nbody):
            send(
                f"{root}/bodies/{m.body(b).name}",
                indexes=idx,
                columns=rr.Transform3D.columns(translation=e["xpos"][:n, b], quaternion=_xyzw(e["xquat"][:n, b])),
            )
        cmd, meas = record.command[:n], record.measured[:n]
        for k, name in enumerate(("vx", "vy", "yaw")):
            send(f"{root}/velocity/{name}/command", indexes=idx, columns=rr.Scalars.columns(scalars=cmd[:, k]))
            send(f"{root}/velocity/{name}/measured", indexes=idx, columns=rr.Scalars.columns(scalars=meas[:, k]))
        for series, name in ((e["q"][:n], "position"), (e["target"][:n], "target"), (record.tau[:n], "torque")):
            send(f"{root}/joints/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=series))
        self.rec.log(f"{root}/joints", rr.SeriesLines(names=env.contract.joint_names), static=True)
        series = step_metrics(record, dt)
        for k in ("tracking_error", "joint_power", "action_rate"):
            send(f"{root}/metrics/{k}", indexes=idx, columns=rr.Scalars.columns(scalars=series[k][:n]))
        if e["scan_clean"] is not None:
            lengths = [e["scan_clean"].shape[1]] * n
            for key, col in (("scan_clean", (170, 170, 170)), ("scan_noisy", (255, 140, 0))):
                path = f"{root}/height_map/{key.split('_')[1]}"
                self.rec.log(path, rr.Points3D.from_fields(colors=[col], radii=[0.012]), static=True)
                pts = e[key][:n].reshape(-1, 3)
                send(path, indexes=idx, columns=rr.Points3D.columns(positions=pts).partition(lengths))
        if e["latent"] is not None:
            z = e["latent"][:n]
            send(f"{root}/latent/values", indexes=idx, columns=rr.Scalars.columns(scalars=z))
            # bar chart as 2D boxes, one per dimension (column-wise; rr.BarChart takes one tensor per call);
            # heights scaled so that the episode's largest |z| is L / 2: the chart is about square, not
            # a flat line, whatever the latent's scale (its values are in latent/values)
            L = z.shape[1]
            zs = z * (L / 2 / max(float(np.abs(z).max()), 1e-9))
            centers = np.stack([np.tile(np.arange(L, dtype=float), n), -zs.ravel() / 2], axis=1)  # 2D y is down
            halves = np.stack([np.full(n * L, 0.4), np.abs(zs.ravel()) / 2], axis=1)
            self.rec.log(f"{root}/latent/bars", rr.Boxes2D.from_fields(colors=[(90, 160, 255)]), static=True)
            send(
                f"{root}/latent/bars",
                indexes=idx,
                columns=rr.Boxes2D.columns(centers=centers, half_sizes=halves).partition([L] * n),
            )
            pca = latent_pca(z, PCA_WARMUP)
            pca[:, 1] *= -1  # 2D views point y down: keep the second axis up
            radius = 0.01 * max(float(np.ptp(pca)), 1e-6)
            self.rec.log(f"{root}/latent/pca", rr.Points2D.from_fields(radii=[radius]), static=True)
            send(f"{root}/latent/pca", indexes=idx, columns=rr.Points2D.columns(positions=pca))

    def summary(self, result: dict) -> None:
        """The run's summary metrics and provenance as a markdown document."""
        self._blueprint_now()  # the run is complete: every tab
        lines = ["# cmr-sim2sim run", "", "| metric | mean | std |", "|---|---|---|"]
        for k, v in result["summary"].items():
            lines.append(f"| {k} | {v['mean']:.4g} | {v['std']:.4g} |")
        prov = {k: v for k, v in result["provenance"].items() if k != "contract"}
        lines += ["", "## provenance", "", "```json", json.dumps(prov, indent=2), "```"]
        self.rec.log("summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)

    def campaign_summary(self, result: dict) -> None:
        """A campaign's runs (falls, tracking, progress, success) as the summary document."""
        rows = [run_row(r) for r in result["runs"]]
        lines = ["# cmr-sim2sim campaign", "", "| " + " | ".join(rows[0]) + " |", "|---" * len(rows[0]) + "|"]
        for row in rows:
            lines.append("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in row.values()) + " |")
        self.rec.log("summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)

    def _add_tab(self, tab: EpisodeTab) -> None:
        """An episode's tab; the blueprint goes out at 1, 2, 4, ... tabs (O(N) layouts for N episodes: one
        per episode was O(N^2)), and whole at the end (`close`, `summary`)."""
        self.tabs.append(tab)
        if len(self.tabs) & (len(self.tabs) - 1) == 0:
            self._blueprint_now()

    def _blueprint_now(self) -> None:
        """Send the blueprint with every tab so far, unless it has gone out already."""
        if self._send_blueprint and self.tabs and self._tabs_sent != len(self.tabs):
            self.rec.send_blueprint(blueprint(self.tabs))
            self._tabs_sent = len(self.tabs)

    def close(self) -> None:
        """Flush everything; move the .rrd into place (also after an interrupted run)."""
        try:
            self._blueprint_now()
            self.rec.flush()
        finally:
            self.rec.disconnect()
            if self._server is not None:
                self._server.terminate()
                self._server.wait(timeout=10)
            if self._out is not None and self.tmp_path.exists():
                self._out.commit()


def latent_pca(z: np.ndarray, warmup: int) -> np.ndarray:
    """(n, 2) projection of latents onto the two principal axes of the first `warmup` steps."""
    ref = z[: max(2, min(warmup, len(z)))]
    mu = ref.mean(axis=0)
    if len(ref) < 2 or z.shape[1] < 2:
        return np.zeros((len(z), 2))
    _, _, vt = np.linalg.svd(ref - mu, full_matrices=False)
    axes = vt[:2] if vt.shape[0] >= 2 else np.vstack([vt, np.zeros_like(vt)])
    return (z - mu) @ axes.T
