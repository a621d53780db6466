"""The policy contract: everything the runtime needs to know about a policy, in one versioned structure.

A contract is read from an ONNX file's metadata (key ``cmr_contract``, JSON) or from a sidecar TOML
file, and validated against the ONNX input and output shapes before any physics runs.

Frames and units: commands are (vx, vy) in m/s in the pelvis yaw (heading) frame and yaw rate in
rad/s; ``base_lin_vel`` and ``base_ang_vel`` are in the pelvis (body) frame; ``projected_gravity`` is
the unit gravity direction (0, 0, -1) in the pelvis frame; joint positions are relative to the
default pose (rad), joint velocities in rad/s. Every observation value is the physical value times
its scale, optionally clipped. The joint target is ``default + action_scale * clip(action)``.
"""

from __future__ import annotations

import dataclasses
import json
import math

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10 (the robot's computer): the same parser as tomli
    import tomli as tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError

CONTRACT_VERSION = 1
METADATA_KEY = "cmr_contract"

# Fixed-size observation terms (name -> dim); joint, action, phase and map terms are sized below.
FIXED_TERM_DIMS = {
    "command": 3,  # (vx, vy, yaw rate), heading frame
    "command_lin_vel": 2,  # (vx, vy), heading frame
    "command_ang_vel": 1,  # yaw rate
    "base_lin_vel": 3,  # pelvis frame
    "base_ang_vel": 3,  # pelvis frame
    "projected_gravity": 3,  # pelvis frame
}
JOINT_TERMS = ("dof_pos", "dof_vel")  # one value per obs joint
PHASE_TERMS = ("sin_phase", "cos_phase")  # one value per gait phase
# a motion clip's reference (`Motion`): the clip's joint positions (absolute rad) and velocities, one pair
# per action joint; the reference anchor's orientation seen from the robot's anchor, rot6 (6 values); the
# reference anchor's position seen from the robot's anchor (m, its frame: needs the base's position)
MOTION_TERMS = {"motion_command": None, "motion_ref_ori_b": 6, "motion_anchor_pos_b": 3}
TERM_NAMES = (*FIXED_TERM_DIMS, *JOINT_TERMS, "last_action", *PHASE_TERMS, "height_map", "history", *MOTION_TERMS)
QUAT_ORDERS = ("wxyz", "xyzw")
MOTION_SOURCES = ("model", "file")  # a clip's reference: the model's outputs, or a motion file (policy.motion_file)
HISTORY_LAYOUTS = ("term_major", "frame_major")
MIN_SIM_DT = 1e-4  # s
MIN_CONTROL_DT, MAX_CONTROL_DT = 0.001, 0.05  # s: a 1000 Hz to 20 Hz policy
COMMAND_KEYS = ("vx", "vy", "yaw")  # m/s, m/s, rad/s (heading frame)


@dataclass
class Term:
    """One observation term: its name, per-value scale and optional symmetric clip."""

    name: str
    scale: float | list[float] = 1.0
    clip: float | None = None


@dataclass
class GaitPhase:
    """Gait clock: phases advance by 2 pi dt / period and wrap into [-pi, pi); held while standing."""

    period: float = 1.0  # s
    offsets: list[float] = field(default_factory=lambda: [0.0, math.pi])  # rad, initial phase per foot
    stand_threshold: float = 0.01  # |v| and |yaw rate| below this: phases held at stand_value
    stand_value: float = math.pi  # rad


@dataclass
class History:
    """A stack of past frames of some terms: term-major [t1 frames.., t2 frames..] or frame-major."""

    length: int
    terms: list[Term]
    layout: str = "frame_major"
    newest_first: bool = True


@dataclass
class HeightMap:
    """Egocentric grid: value = pelvis height - terrain height - offset, clipped; rows along +x."""

    rows: int = 15
    cols: int = 15
    spacing: float = 0.1  # m
    offset: float = 0.0  # m
    clip: list[float] = field(default_factory=lambda: [-1.0, 1.0])


@dataclass
class Recurrent:
    """A recurrent state tensor fed back from `output` to `input` each step (zeros at reset)."""

    input: str
    output: str
    shape: list[int]


@dataclass
class Motion:
    """A motion-tracking policy's clip, its reference computed by the model itself from `time_input` (the
    frame, one per control period): the reference joints' positions and velocities (action-joint order),
    the anchor body's position (m) and orientation (quaternion in `quat_order`) in the clip's world frame.
    The clip's length is the model's (`policy.motion`: where its reference stops changing)."""

    source: str = "model"  # where the reference comes from: the model (through time_input) or a motion file
    time_input: str = "time_step"
    joint_pos_output: str = "joint_pos"
    joint_vel_output: str = "joint_vel"
    anchor_pos_output: str = "ref_pos_xyz"
    anchor_quat_output: str = "ref_quat_xyzw"
    quat_order: str = "xyzw"
    anchor_body: str = "torso_link"  # the robot's body whose frame the reference anchor is compared with
    # the anchor's row in the anchor outputs when they hold every tracked body ([1, B, 3], [1, B, 4]:
    # BeyondMimic's body_pos_w, body_quat_w); -1: they hold the anchor alone ([1, 3], [1, 4])
    anchor_index: int = -1
    body_names: list[str] = field(default_factory=list)  # the bodies' rows (anchor_index >= 0): for MPJPE
    action_scale_rule: str = ""  # where the action scale came from, when not from the model's metadata
    timing_rule: str = ""  # where sim_dt and decimation came from, when not from the model's metadata


@dataclass
class PolicyContract:
    """Joints, gains, action mapping, timing, observation layout and the ONNX I/O names of a policy."""

    joint_names: list[str]  # every joint the runtime drives by PD (action joints and held ones)
    default_pos: list[float]  # rad, per joint_names
    kp: list[float]  # N m / rad, per joint_names
    kd: list[float]  # N m s / rad, per joint_names
    terms: list[Term]
    action_joints: list[str] = field(default_factory=list)  # policy output order; default joint_names
    obs_joints: list[str] = field(default_factory=list)  # order of dof_pos/dof_vel; default joint_names
    action_scale: float | list[float] = 0.25
    action_clip: float | None = None
    # rad, per action joint: target = action_offset + action_scale * clip(action); None: their default_pos
    action_offset: list[float] | None = None
    # the velocity commands the policy was trained for, {"vx": [lo, hi] m/s, "vy": [lo, hi] m/s, "yaw":
    # [lo, hi] rad/s} in the heading frame; cmr-sim2sim draws from them and the robot clamps to them
    commands: dict[str, list[float]] | None = None
    sim_dt: float = 0.005  # s
    decimation: int = 4  # physics substeps per policy step
    phase: GaitPhase | None = None
    history: History | None = None
    height_map: HeightMap | None = None
    obs_input: str = "obs"
    action_output: str = "action"
    latent_output: str | None = None
    recurrent: list[Recurrent] = field(default_factory=list)
    motion: Motion | None = None  # a motion-tracking policy's clip (None: a velocity-command policy)
    locked_joints: dict[str, float] = field(default_factory=dict)  # joint -> angle (rad): welded, not driven
    name: str = ""
    version: int = CONTRACT_VERSION

    def __post_init__(self) -> None:
        # empty action/obs joint lists mean joint_names; wrong types are left for validate() to name
        for key in ("action_joints", "obs_joints"):
            v = getattr(self, key)
            if isinstance(v, list | tuple):
                setattr(self, key, list(v) or (list(self.joint_names) if isinstance(self.joint_names, list) else []))

    @property
    def control_dt(self) -> float:
        """Policy period (s)."""
        return self.sim_dt * self.decimation

    def term_dim(self, name: str) -> int:
        """Number of values a term contributes to the observation."""
        if name in FIXED_TERM_DIMS:
            return FIXED_TERM_DIMS[name]
        if name in JOINT_TERMS:
            return len(self.obs_joints)
        if name == "last_action":
            return len(self.action_joints)
        if name in PHASE_TERMS:
            return len(self.phase.offsets) if self.phase else 0
        if name == "height_map":
            return self.height_map.rows * self.height_map.cols if self.height_map else 0
        if name == "history":
            h = self.history
            return h.length * sum(self.term_dim(t.name) for t in h.terms) if h else 0
        if name == "motion_command":
            return 2 * len(self.action_joints)
        if name in MOTION_TERMS:
            return MOTION_TERMS[name]
        raise CmrError(f"contract: unknown observation term '{name}' (known: {', '.join(TERM_NAMES)})")

    def term_slices(self) -> dict[str, tuple[int, int]]:
        """(start, stop) of each term within the observation vector."""
        out, i = {}, 0
        for t in self.terms:
            d = self.term_dim(t.name)
            out[t.name] = (i, i + d)
            i += d
        return out

    @property
    def obs_dim(self) -> int:
        return sum(self.term_dim(t.name) for t in self.terms)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    # ------------------------------------------------------------------ validation
    def check_fields(self) -> None:
        """Types and ranges of every field, naming the field: numbers finite, gains >= 0, scales and
        clips > 0, timing of a 20-1000 Hz policy, lists one value per joint."""
        f = "contract: "
        checks.strings(f + "joint_names", self.joint_names)
        n = len(self.joint_names)
        if n == 0:
            raise CmrError("contract: joint_names is empty")
        if len(set(self.joint_names)) != n:
            dup = next(j for j in self.joint_names if self.joint_names.count(j) > 1)
            raise CmrError(f"contract: joint_names has '{dup}' twice")
        checks.numbers(f + "default_pos", self.default_pos, n)
        checks.numbers(f + "kp", self.kp, n, lo=0.0)
        checks.numbers(f + "kd", self.kd, n, lo=0.0)
        self._check_actions(f)
        self._check_timing(f)
        self._check_observation(f)
        self._check_names(f)

    def _check_actions(self, f: str) -> None:
        """Action joints, scale, clip and offset; the command ranges."""
        checks.strings(f + "action_joints", self.action_joints)
        checks.strings(f + "obs_joints", self.obs_joints)
        if isinstance(self.action_scale, list | tuple):
            checks.numbers(f + "action_scale", self.action_scale, len(self.action_joints), lo=0.0, lo_open=True)
        else:
            checks.number(f + "action_scale", self.action_scale, 0.0, lo_open=True)
        if self.action_clip is not None:
            checks.number(f + "action_clip", self.action_clip, 0.0, lo_open=True)
        if self.action_offset is not None:
            checks.numbers(f + "action_offset", self.action_offset, len(self.action_joints))
        if self.commands is not None:
            if not isinstance(self.commands, dict):
                raise CmrError(f"contract: commands must be a table vx/vy/yaw = [low, high], found {self.commands!r}")
            for k, v in self.commands.items():
                if k not in COMMAND_KEYS:
                    raise CmrError(f"contract: commands has unknown key '{k}' (known: {', '.join(COMMAND_KEYS)})")
                lo, hi = checks.numbers(f"{f}commands.{k}", v, 2)
                if lo > hi:
                    raise CmrError(f"contract: commands.{k} must be [low, high] with low <= high, found {v}")

    def _check_timing(self, f: str) -> None:
        """A 20-1000 Hz policy: sim_dt and decimation."""
        checks.number(f + "sim_dt", self.sim_dt, MIN_SIM_DT, MAX_CONTROL_DT)
        checks.integer(f + "decimation", self.decimation, 1, 1000)
        dt = self.sim_dt * self.decimation
        if not MIN_CONTROL_DT <= dt <= MAX_CONTROL_DT:
            raise CmrError(
                f"contract: sim_dt x decimation = {dt:g} s, expected a 20-1000 Hz policy "
                f"({MIN_CONTROL_DT:g} .. {MAX_CONTROL_DT:g} s)"
            )

    def _check_observation(self, f: str) -> None:
        """Term scales and clips, the gait clock, the history and the height map."""
        for where, terms in (("terms", self.terms), ("history.terms", self.history.terms if self.history else [])):
            for i, t in enumerate(terms):
                w = f"{f}{where}[{i}] ('{t.name}')"
                if isinstance(t.scale, list | tuple):
                    checks.numbers(w + " scale", t.scale)
                else:
                    checks.number(w + " scale", t.scale)
                if t.clip is not None:
                    checks.number(w + " clip", t.clip, 0.0, lo_open=True)
        if self.phase is not None:
            p = self.phase
            checks.number(f + "phase.period", p.period, 0.0, 60.0, lo_open=True)
            checks.numbers(f + "phase.offsets", p.offsets)
            if not p.offsets:
                raise CmrError("contract: phase.offsets is empty, expected one offset per gait phase")
            checks.number(f + "phase.stand_threshold", p.stand_threshold, 0.0)
            checks.number(f + "phase.stand_value", p.stand_value)
        if self.history is not None:
            checks.integer(f + "history.length", self.history.length, 1, 1000)
            if not isinstance(self.history.newest_first, bool):
                raise CmrError(
                    f"contract: history.newest_first must be true or false, found {self.history.newest_first!r}"
                )
            if not isinstance(self.history.layout, str) or self.history.layout not in HISTORY_LAYOUTS:
                raise CmrError(
                    f"contract: history.layout must be one of {', '.join(HISTORY_LAYOUTS)}, "
                    f"found {self.history.layout!r}"
                )
        if self.height_map is not None:
            h = self.height_map
            checks.integer(f + "height_map.rows", h.rows, 1, 201)
            checks.integer(f + "height_map.cols", h.cols, 1, 201)
            checks.number(f + "height_map.spacing", h.spacing, 0.0, 1.0, lo_open=True)
            checks.number(f + "height_map.offset", h.offset, -10.0, 10.0)
            lo, hi = checks.numbers(f + "height_map.clip", h.clip, 2)
            if lo >= hi:
                raise CmrError(f"contract: height_map.clip must be [low, high] with low < high, found {h.clip}")

    def _check_names(self, f: str) -> None:
        """Input and output names, locked joints, recurrent states."""
        for key in ("obs_input", "action_output"):
            if not isinstance(getattr(self, key), str) or not getattr(self, key):
                raise CmrError(f"contract: {key} must be a non-empty string, found {getattr(self, key)!r}")
        if self.latent_output is not None:
            checks.string(f + "latent_output", self.latent_output)
        checks.string(f + "name", self.name)
        if not isinstance(self.locked_joints, dict):
            raise CmrError(f"contract: locked_joints must be a table joint = angle, found {self.locked_joints!r}")
        for j, angle in self.locked_joints.items():
            checks.number(f"{f}locked_joints.{j}", angle, -2 * math.pi, 2 * math.pi)
            if j in self.joint_names:
                raise CmrError(f"contract: joint '{j}' is both in joint_names and in locked_joints")
        if self.motion is not None:
            mo = self.motion
            for key in ("time_input", "joint_pos_output", "joint_vel_output", "anchor_pos_output",
                        "anchor_quat_output", "anchor_body"):
                checks.string(f"{f}motion.{key}", getattr(mo, key))
            checks.integer(f"{f}motion.anchor_index", mo.anchor_index, -1, 1000)
            if mo.source not in MOTION_SOURCES:
                raise CmrError(f"contract: motion.source must be one of {', '.join(MOTION_SOURCES)}, "
                               f"found {mo.source!r}")
            if mo.body_names and not (0 <= mo.anchor_index < len(mo.body_names)
                                      and mo.body_names[mo.anchor_index] == mo.anchor_body):
                raise CmrError(f"contract: motion.body_names row {mo.anchor_index} is not the anchor "
                               f"'{mo.anchor_body}'")
            if mo.quat_order not in QUAT_ORDERS:
                raise CmrError(f"contract: motion.quat_order must be one of {', '.join(QUAT_ORDERS)}, "
                               f"found {mo.quat_order!r}")
        elif any(t.name in MOTION_TERMS for t in self.terms):
            t = next(t.name for t in self.terms if t.name in MOTION_TERMS)
            raise CmrError(f"contract: term '{t}' is a motion clip's, but the contract has no [motion] table")
        for i, r in enumerate(self.recurrent):
            checks.string(f"{f}recurrent[{i}].input", r.input)
            checks.string(f"{f}recurrent[{i}].output", r.output)
            if not isinstance(r.shape, list) or not r.shape:
                raise CmrError(f"contract: recurrent[{i}].shape must be a list of sizes, found {r.shape!r}")
            for k, d in enumerate(r.shape):
                checks.integer(f"{f}recurrent[{i}].shape[{k}]", d, 1, 1 << 20)

    def validate(self) -> None:
        """Check field types and ranges, then internal consistency; raise CmrError naming the first problem."""
        self.check_fields()
        for key in ("action_joints", "obs_joints"):
            missing = [j for j in getattr(self, key) if j not in self.joint_names]
            if missing:
                raise CmrError(f"contract: {key} names '{missing[0]}', which is not in joint_names")
        if isinstance(self.action_scale, list) and len(self.action_scale) != len(self.action_joints):
            raise CmrError(
                f"contract: action_scale has {len(self.action_scale)} values, "
                f"expected {len(self.action_joints)} (one per action joint)"
            )
        for t in self.terms + (self.history.terms if self.history else []):
            dim = self.term_dim(t.name)
            if t.name in PHASE_TERMS and self.phase is None:
                raise CmrError(f"contract: term '{t.name}' needs an [observation.phase] table")
            if t.name == "height_map" and self.height_map is None:
                raise CmrError("contract: term 'height_map' needs an [observation.height_map] table")
            if t.name == "history" and self.history is None:
                raise CmrError("contract: term 'history' needs an [observation.history] table")
            if isinstance(t.scale, list) and len(t.scale) != dim:
                raise CmrError(f"contract: term '{t.name}' scale has {len(t.scale)} values, expected {dim}")
        if self.history:
            if self.history.layout not in HISTORY_LAYOUTS:
                raise CmrError(f"contract: history layout '{self.history.layout}', expected one of {HISTORY_LAYOUTS}")
            if self.history.length < 1:
                raise CmrError(f"contract: history length must be >= 1, found {self.history.length}")
            bad = [t.name for t in self.history.terms if t.name == "history"]
            if bad:
                raise CmrError("contract: history cannot contain 'history'")

    def validate_io(self, inputs: dict[str, list], outputs: dict[str, list]) -> None:
        """Check the contract against ONNX input/output shapes ({name: [dims]}; dims may be str/None)."""
        self.validate()
        if self.obs_input not in inputs:
            raise CmrError(f"contract: observation input '{self.obs_input}' not in model inputs {sorted(inputs)}")
        want = self.obs_dim
        got = inputs[self.obs_input][-1]
        if isinstance(got, int) and got != want:
            parts = ", ".join(f"{t.name} {self.term_dim(t.name)}" for t in self.terms)
            raise CmrError(
                f"contract: observation terms sum to {want} ({parts}), but model input '{self.obs_input}' has {got}"
            )
        if self.action_output not in outputs:
            raise CmrError(f"contract: action output '{self.action_output}' not in model outputs {sorted(outputs)}")
        got = outputs[self.action_output][-1]
        if isinstance(got, int) and got != len(self.action_joints):
            raise CmrError(
                f"contract: action_joints has {len(self.action_joints)} joints, "
                f"but model output '{self.action_output}' has {got}"
            )
        if self.latent_output and self.latent_output not in outputs:
            raise CmrError(f"contract: latent output '{self.latent_output}' not in model outputs {sorted(outputs)}")
        if self.motion is not None and self.motion.source == "model":
            self._validate_motion_io(inputs, outputs)
        for r in self.recurrent:
            for kind, name, table in (("input", r.input, inputs), ("output", r.output, outputs)):
                if name not in table:
                    raise CmrError(f"contract: recurrent {kind} '{name}' not in model {kind}s {sorted(table)}")
                shape = table[name]
                fixed = [d for d in shape[1:] if isinstance(d, int)]
                if len(shape) != len(r.shape) or fixed != [
                    d for d, s in zip(r.shape[1:], shape[1:]) if isinstance(s, int)
                ]:
                    raise CmrError(f"contract: recurrent {kind} '{name}' has shape {shape}, contract says {r.shape}")


    def _validate_motion_io(self, inputs: dict[str, list], outputs: dict[str, list]) -> None:
        """The clip's time input (1 value) and reference outputs, each of its width, in the model."""
        mo, n = self.motion, len(self.action_joints)
        if mo.time_input not in inputs:
            raise CmrError(f"contract: motion time input '{mo.time_input}' not in model inputs {sorted(inputs)}")
        want = [(mo.time_input, inputs, 1, "input"), (mo.joint_pos_output, outputs, n, "output"),
                (mo.joint_vel_output, outputs, n, "output"), (mo.anchor_pos_output, outputs, 3, "output"),
                (mo.anchor_quat_output, outputs, 4, "output")]
        for name, table, width, kind in want:
            if name not in table:
                raise CmrError(f"contract: motion {kind} '{name}' not in model {kind}s {sorted(table)}")
            got = table[name][-1] if table[name] else 1
            if isinstance(got, int) and got != width:
                raise CmrError(f"contract: motion {kind} '{name}' has width {got}, expected {width}")
        for name in (mo.anchor_pos_output, mo.anchor_quat_output):  # one body, or a row per tracked body
            shape, rows = outputs[name], 3 if mo.anchor_index >= 0 else 2
            bodies = shape[1] if len(shape) == 3 else None
            if len(shape) != rows or (isinstance(bodies, int) and bodies <= mo.anchor_index):
                what = f"[1, B, {shape[-1]}] with B > {mo.anchor_index}" if rows == 3 else f"[1, {shape[-1]}]"
                raise CmrError(f"contract: motion output '{name}' has shape {shape}, expected {what} "
                               f"(motion.anchor_index {mo.anchor_index})")


# ---------------------------------------------------------------------- parsing
def _terms(raw: list, where: str) -> list[Term]:
    if not isinstance(raw, list) or (where == "terms" and not raw):
        raise CmrError(f"contract: {where} must be a non-empty list of terms, found {raw!r}")
    out = []
    for i, t in enumerate(raw):
        if isinstance(t, str):
            t = {"name": t}
        if not isinstance(t, dict) or "name" not in t:
            raise CmrError(f"contract: {where}[{i}] must be a table with a 'name'")
        if not isinstance(t["name"], str) or t["name"] not in TERM_NAMES:
            raise CmrError(f"contract: unknown observation term '{t['name']}' (known: {', '.join(TERM_NAMES)})")
        unknown = set(t) - {"name", "scale", "clip"}
        if unknown:
            raise CmrError(f"contract: {where}[{i}] ('{t['name']}') has unknown key '{sorted(unknown)[0]}'")
        out.append(Term(name=t["name"], scale=t.get("scale", 1.0), clip=t.get("clip")))
    return out


def from_table(cls, raw: Any, where: str, **conv):
    """Build dataclass `cls` from a table (None: None), naming an unknown key or a bad value in one line."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise CmrError(f"contract: {where} must be a table")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(raw) - names
    if unknown:
        raise CmrError(f"contract: {where} has unknown key '{sorted(unknown)[0]}'")
    kwargs = dict(raw)
    for k, fn in conv.items():
        if k in kwargs:
            kwargs[k] = fn(kwargs[k])
    try:
        return cls(**kwargs)
    except TypeError as e:
        raise CmrError(f"contract: {where}: {e}") from None


def from_dict(raw: dict[str, Any]) -> PolicyContract:
    """Build and validate a contract from its dict form (as in TOML or metadata JSON)."""
    if not isinstance(raw, dict):
        raise CmrError("contract: expected a table at the top level")
    version = raw.get("version", CONTRACT_VERSION)
    if version != CONTRACT_VERSION:
        raise CmrError(f"contract: version {version} is not supported (this runtime reads version {CONTRACT_VERSION})")
    for key in ("joint_names", "default_pos", "kp", "kd", "terms"):
        if key not in raw:
            raise CmrError(f"contract: missing key '{key}'")
    d = dict(raw)
    d["terms"] = _terms(d["terms"], "terms")
    d["phase"] = from_table(GaitPhase, d.get("phase"), "phase")
    d["history"] = from_table(History, d.get("history"), "history", terms=lambda v: _terms(v, "history.terms"))
    d["height_map"] = from_table(HeightMap, d.get("height_map"), "height_map")
    rec = d.get("recurrent", [])
    if not isinstance(rec, list):
        raise CmrError(f"contract: recurrent must be a list of tables, found {rec!r}")
    d["recurrent"] = [from_table(Recurrent, r, f"recurrent[{i}]") for i, r in enumerate(rec)]
    d["motion"] = from_table(Motion, d.get("motion"), "motion")
    c = from_table(PolicyContract, d, "top level")
    c.validate()
    return c


def read_toml(path: str | Path) -> dict[str, Any]:
    """The raw table of a sidecar TOML contract (complete, or the keys another framework's ONNX
    metadata lacks), without validating it."""
    path = Path(path)
    if path.is_dir():
        raise CmrError(f"contract file {path}: is a folder, expected a TOML file")
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CmrError(f"contract file not found: {path}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise CmrError(f"contract file {path}: not valid TOML ({' '.join(str(e).split())})") from None


def load_toml(path: str | Path) -> PolicyContract:
    """Read and validate a sidecar TOML contract."""
    raw = read_toml(path)
    try:
        return from_dict(raw)
    except CmrError as e:
        raise CmrError(f"{path}: {e}") from None


def from_json(text: str, where: str = "metadata") -> PolicyContract:
    """Read a contract from its JSON text (ONNX metadata value)."""
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as e:
        raise CmrError(f"{where}: '{METADATA_KEY}' is not valid JSON ({e})") from None
    return from_dict(raw)
