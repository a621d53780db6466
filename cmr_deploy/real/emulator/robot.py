"""A G1 that speaks the robot's wire: the project's G1 in MuJoCo (the one environment, `sim.env.G1Env`,
on any evaluation terrain) behind rt/lowstate and rt/lowcmd, for rehearsing `cmr-deploy` with no robot.

What it does as the G1 does: LowState at 500 Hz with a `tick` (ms since start), the vendor's CRC and a
`mode_machine`; the IMU from the pelvis IMU site (quaternion w, x, y, z, body to world; gyroscope rad/s
and accelerometer m/s^2 in the pelvis frame); motors in motor order (`core.g1`). It takes the newest
LowCmd, checks its CRC and `mode_machine` (frames that fail are dropped, as the robot drops them), and
applies each enabled motor's PD with the latest command at every physics step (500 Hz; `motor_law`, its
damping integrated implicitly), clamped to the joint's effort limit; a disabled
motor (mode 0) or no command yet: no torque. A wireless remote (`remote`) is fed from a script of stick and
button values. The remote script's and the faults' times count from the first LowCmd the emulator
accepts (the controller's start), so a rehearsal's presses and faults land in the same state of
cmr-deploy however long either process took to start.

cmr-sim2sim's reality-gap axes (`--perturb`) act as they do there: the model's (gains, effort, damping,
friction, armature, mass, foot friction) through the one environment; action_latency_ms delays each
accepted LowCmd; obs_delay_ms sends each LowState this late; the IMU biases are in the LowState's
quaternion and gyroscope; pushes (push_mps every push_interval_s) once the gantry has let go.

The variant (`core.g1_variants`, by `mode_machine`): the emulated robot is that variant's model
(robots/g1_mjcf/: g1_23dof.xml for 4 and 10, g1_29dof_lock_waist.xml for 6, 12, 14, 16; the 29-DOF G1
otherwise), its absent and locked joints welded at 0 rad; their motors report 0 rad (an absent one reports
nothing at all) and take no command.

The robot's own motion control (`motion_service`): active from the start with `motion_control`
(cmr-robot-sim's default, as a G1 starts), it holds the stand pose and overrides every LowCmd until a
client releases it through the motion_switcher service (rt/api/motion_switcher), as cmr-deploy
--release-motion-control and the vendor's MotionSwitcherClient do.

What it does not: the robot's own walking controller, motor dynamics beyond MuJoCo's armature and damping,
sensor noise (but for the gyroscope's GYRO_NOISE, so that a still robot's IMU is not frozen bit for bit),
the real network. It runs in real time (a deadline loop; overruns are counted); there is
no lockstep mode, so tests see real scheduling jitter, as a robot would.

A gantry (`gantry`) holds the pelvis (a spring-damper on its position and orientation) until `band_s` seconds
after the first command that holds a pose (kp > 0: cmr-deploy's ramp), as a real G1 hangs on its
gantry through damping, the ramp and the hold and is lowered as the policy takes over; the default
3.5 s is cmr-deploy's ramp (2 s) and hold (1 s) and half a second of the policy.

Faults (`--fault KIND@START[+DURATION][:VALUE]`): the kinds of the registry `faults.KINDS` (each with
what it does), the wire's counted from the first accepted LowCmd, the robot's health report's from
the emulator's start.
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections import deque
from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy.core.contract import PolicyContract, Term
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, HOLD_KD, HOLD_KP, stand_pose
from cmr_deploy.core.robot_file import ROBOTS_DIR
from cmr_deploy.policy.observation import tilt
from cmr_deploy.real.dds import wire
from cmr_deploy.real.emulator import faults
from cmr_deploy.real.emulator.config import EmulatorConfig
from cmr_deploy.real.emulator.faults import HEALTH_MOTOR, Fault
from cmr_deploy.real.emulator.gantry import Gantry
from cmr_deploy.real.emulator.motion_service import MotionService
from cmr_deploy.real.emulator.remote import KeyRemote, load_remote, remote_at
from cmr_deploy.sim.env import EnvConfig, G1Env
from cmr_deploy.sim.perturb import episode_biases
from cmr_deploy.sim.sensors import HeightScanner
from cmr_deploy.sim.terrain import make_terrain

RATE = 500.0  # Hz: LowState and physics
GYRO_NOISE = 2e-4  # rad/s, std of the reported gyroscope's white noise: a MEMS gyro's order at 500 Hz
NOMINAL_C = 35  # degrees C both temperature sensors of every motor report when no fault is active


def motor_contract(robot: str | Path | None = None) -> PolicyContract:
    """Every G1 motor the robot file has a joint, in motor order (a variant's model lacks some), no gains
    (the emulator's actuators are torque motors), 500 Hz."""
    from cmr_deploy.core.robot_file import compile_robot

    m = compile_robot(robot)
    names = [j for j in G1_MOTORS if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) >= 0]
    pose = np.asarray(stand_pose())[[G1_MOTORS.index(j) for j in names]].tolist()
    n = len(names)
    return PolicyContract(joint_names=names, default_pos=pose, kp=[0.0] * n, kd=[0.0] * n,
                          terms=[Term("command")], action_joints=[], sim_dt=1.0 / RATE, decimation=1,
                          name="emulator")


def motor_law(
    mc: np.ndarray,
    q: np.ndarray,
    kp_scale: float | np.ndarray,
    kd_scale: float | np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The motors' law for the first len(q) motor commands `mc` (LowCmd's motor_cmd records), split for
    MuJoCo: tau = tau_ff + s_p kp (q_cmd - q) + s_d kd (dq_cmd - dq) is (ctrl, kd) with ctrl every term but
    the damping's and kd = s_d kd the actuator's velocity bias, which MuJoCo's implicitfast integrator
    integrates implicitly. The G1's drivers close their PD far faster than the 500 Hz of the wire; an
    explicit kd at 2 ms steps made the light wrists and shoulders chatter at 5-10 rad/s under a damping
    frame. A disabled motor (mode 0) gives none. s_p, s_d: the delivered gains / the commanded."""
    n = len(q)
    on = mc["mode"][:n] == 1
    kd = np.where(on, kd_scale * mc["kd"][:n], 0.0)
    ctrl = mc["tau"][:n] + kp_scale * mc["kp"][:n] * (mc["q"][:n] - q) + kd * mc["dq"][:n]
    return np.where(on, ctrl, 0.0), kd


def _hold_command() -> np.ndarray:
    """A LowCmd that holds the stand pose with the hold gains on every motor."""
    cmd, n = wire.new_cmd(), len(G1_MOTORS)
    mc = cmd["motor_cmd"]
    mc["mode"][:n], mc["q"][:n], mc["kp"][:n], mc["kd"][:n] = 1, stand_pose(), HOLD_KP, HOLD_KD
    return cmd


class Emulator:
    """The simulated G1 (no DDS here: `step(cmd)` -> LowState record), so tests can drive it directly."""

    def __init__(self, cfg: EmulatorConfig):
        from cmr_deploy.core.g1_variants import VARIANTS

        self.cfg = cfg
        v = VARIANTS.get(cfg.mode_machine)  # the variant it reports and is: its model (absent and locked
        if v is not None and not v.evaluate_on:  # joints welded); an unknown mode_machine: the 29-DOF G1
            raise CmrError(f"--mode-machine {cfg.mode_machine}: {v.name} has no legs; no model to emulate it on")
        robot = cfg.robot or (ROBOTS_DIR / v.evaluate_on if v else None)
        self.absent = np.isin(G1_MOTORS, v.absent if v else ())  # motors that report nothing at all
        if cfg.perturb.locked_hold_scale > 0:  # every motor here takes its PD from LowCmd, none is locked
            raise CmrError(
                "--perturb locked_hold_scale: the emulator locks no joints (cmr-deploy holds a policy's "
                "locked joints by PD over the wire; kp_scale / kd_scale scale what the motors apply)"
            )
        contract = motor_contract(robot)
        self.motors = np.array([G1_MOTORS.index(j) for j in contract.joint_names])  # motor index per model joint
        env_cfg = EnvConfig(perturb=cfg.perturb, hang_m=cfg.hang_m, **({"robot": robot} if robot else {}))
        self.env = env = G1Env(contract, make_terrain(cfg.terrain, cfg.difficulty, cfg.seed), env_cfg)
        m, self.data = env.model, env.data
        act = env.robot.act_idx
        m.actuator_gainprm[act, 0] = 1.0  # torque motors: tau = ctrl, clamped to the actuator's force range
        m.actuator_biasprm[act, :3] = 0.0
        # motor_law's damping is the actuators' velocity bias, implicit only under implicitfast (a robot file
        # that sets no integrator gets MuJoCo's Euler, which would apply it explicitly: the wrists chatter)
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        self.act, self.qadr, self.dadr = act, env.robot.qpos_idx, env.robot.dof_idx
        acc = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "imu_lin_acc")
        if acc < 0:
            raise CmrError("robot model: needs the pelvis IMU's accelerometer sensor imu_lin_acc")
        self.acc = m.sensor_adr[acc]
        self.pelvis = env.robot.base_body
        self.home = self.data.qpos[env.qadr : env.qadr + 7].copy()
        self.cmd = wire.new_cmd()  # the newest accepted command (all motors disabled at first)
        self.scanner = HeightScanner(*cfg.height_map) if cfg.height_map else None
        self.state = wire.new_state()
        self.state["mode_machine"] = cfg.mode_machine
        self.state["version"] = (1, 0)
        self.remote = load_remote(cfg.remote)
        self.remote_rng = np.random.default_rng([cfg.seed, 0x2E3])
        self.imu_rng = np.random.default_rng([cfg.seed, 0x1A0])
        self.remote_keys: KeyRemote | None = None  # the keyboard's remote (the window's), in place of the script
        self.gantry = Gantry(cfg.band_s, self.home, rigid=cfg.hang_m > 0)
        self.t = 0.0
        self.started_at: float | None = None  # when the first LowCmd was accepted: the script's and faults' zero
        self.counts = {"cmd": 0, "crc_bad": 0, "foreign_mode_machine": 0, "overridden": 0}
        self.service = MotionService(cfg.motion_control)
        self.service_cmd = _hold_command()  # what the active motion control commands: the stand pose, held
        self.k = 0
        # the perturbation's wire-level axes: commands take effect action_latency_ms late; the IMU's biases
        self.latency = cfg.perturb.action_latency_ms / 1000.0
        self.pending: deque = deque()  # (time it takes effect, command)
        self.gyro_bias, self.att_bias = episode_biases(cfg.perturb, np.random.default_rng([cfg.seed, 0xB1A5]))
        self.obs_delay = cfg.perturb.obs_delay_ms / 1000.0  # s each LowState is sent late
        if cfg.perturb.push_mps > 0:  # the pushes' phase and directions, drawn as cmr-sim2sim draws them
            env.perturb_episode(0, np.random.default_rng([cfg.seed, 0x9054]))
        self.truth: dict[str, list] = {"t": [], "heading_velocity": [], "height": [], "tilt": [], "gantry": []}

    def accept(self, rec: np.ndarray) -> bool:
        """Take a LowCmd as the robot would: a bad CRC or another mode_machine is dropped."""
        if not wire.crc_ok(rec):
            self.counts["crc_bad"] += 1
            return False
        if int(rec["mode_machine"]) != self.cfg.mode_machine:
            self.counts["foreign_mode_machine"] += 1
            return False
        if self.service.active:  # the robot's own motion control owns the motors
            self.counts["overridden"] += 1
            return False
        if self.latency > 0:
            self.pending.append((self.t + self.latency, rec))
        else:
            self.cmd = rec
        self.counts["cmd"] += 1
        if self.started_at is None:
            self.started_at = self.t
        mc = rec["motor_cmd"]
        if np.any((mc["mode"][: len(G1_MOTORS)] == 1) & (mc["kp"][: len(G1_MOTORS)] > 0)):
            self.gantry.enabled(self.t)  # a command that holds a pose (damping frames have kp 0)
        return True

    def step(self) -> np.ndarray:
        """One physics step (1/RATE s) under the newest command; the LowState that follows it."""
        while self.pending and self.pending[0][0] <= self.t + 1e-9:
            self.cmd = self.pending.popleft()[1]
        d, pt = self.data, self.cfg.perturb  # kp_scale / kd_scale: the motors' real gains / the commanded
        cmd = self.service_cmd if self.service.active else self.cmd
        ctrl, kd = motor_law(cmd["motor_cmd"][self.motors], d.qpos[self.qadr], pt.kp_scale, pt.kd_scale)
        d.ctrl[self.act] = ctrl  # clamped with the damping to the effort limit: the actuators' force range
        self.env.model.actuator_biasprm[self.act, 2] = -kd
        held = self.gantry.force(self.t, d, self.pelvis, self.env.qadr, self.env.vadr)
        if not held and self.cfg.perturb.push_mps > 0:
            self.env.push(0, d)  # every push_interval_s once free (the one environment's push)
        mujoco.mj_step(self.env.model, d)
        self.t += 1.0 / RATE
        self.k += 1
        if self.k % 10 == 0:  # every 20 ms: the truth cmr-sim2sim's metrics use
            b = self.env.base
            self.env._gather(0)
            self.truth["t"].append(self.t)
            self.truth["heading_velocity"].append(b.heading_velocity()[0].copy())  # vx, vy (m/s), yaw rate
            self.truth["height"].append(self.pelvis_height())
            self.truth["tilt"].append(tilt(b.projected_gravity[0]))
            self.truth["gantry"].append(self.gantry.lift if held else None)  # m raised while it holds; None: free
        return self._state(tau=d.actuator_force[self.act])

    def _state(self, tau: np.ndarray) -> np.ndarray:
        d, s, n = self.data, self.state, len(G1_MOTORS)
        active = self.active_faults()
        if faults.FREEZE_TICK not in active:
            s["tick"] = int(round(self.t * 1000.0)) & 0xFFFFFFFF  # ms
        imu = s["imu_state"]
        if faults.FREEZE_IMU not in active:
            qa = self.env.qadr
            quat = d.qpos[qa + 3 : qa + 7].copy()  # w, x, y, z: pelvis to world
            if self.cfg.perturb.orientation_bias_rad > 0:  # the attitude error R_err: reported R R_err
                err = np.zeros(4)
                mujoco.mju_mat2Quat(err, self.att_bias.reshape(9))
                mujoco.mju_mulQuat(quat, quat, err)
            imu["quaternion"] = quat
            # the pelvis's angular velocity after the step (body frame: the free joint's qvel[3:6], what the
            # pelvis IMU site measures; MuJoCo's gyro sensor holds the value from before the step)
            # a real IMU never reports the same value twice; a static simulated pelvis could, bit for bit
            noise = self.imu_rng.normal(0.0, GYRO_NOISE, 3)
            imu["gyroscope"] = d.qvel[self.env.vadr + 3 : self.env.vadr + 6] + self.gyro_bias + noise
            imu["accelerometer"] = d.sensordata[self.acc : self.acc + 3]  # from the step's start
            w, x, y, z = d.qpos[qa + 3 : qa + 7]
            imu["rpy"] = (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                          math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
                          math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        self._health(s, active)
        ms = s["motor_state"]  # a motor the model lacks (welded at 0 rad, or absent) stays at 0
        ms["q"][self.motors] = d.qpos[self.qadr]
        ms["dq"][self.motors] = d.qvel[self.dadr]
        ms["tau_est"][self.motors] = tau
        ms["mode"][:n] = self.cmd["motor_cmd"]["mode"][:n]
        if self.absent.any():  # a variant without these motors reports nothing for them
            for k in ("q", "dq", "tau_est", "mode", "temperature", "motorstate"):
                ms[k][:n][self.absent] = 0
        if self.remote_keys is not None:
            s["wireless_remote"] = self.remote_keys.frame(self.remote_rng)
        elif self.remote and self.started_at is not None and faults.REMOTE_FREEZE not in active:
            s["wireless_remote"] = remote_at(self.remote, self.t - self.started_at, self.remote_rng)
        return wire.sign(s)

    def active_faults(self) -> dict[str, Fault]:
        """The faults active now, by kind: the wire's count from the first accepted LowCmd (none before it),
        the health faults (`faults.HEALTH`) from the emulator's start."""
        t = None if self.started_at is None else self.t - self.started_at
        return {f.kind: f for f in self.cfg.faults
                if (f.active(self.t) if f.health else (t is not None and f.active(t)))}

    def _health(self, s: np.ndarray, active: dict[str, Fault]) -> None:
        """The health report of the LowState: nominal temperatures and no error bits, unless a fault says
        otherwise (after the IMU is written: tilt and spin change what it reports)."""
        ms, i = s["motor_state"], G1_MOTORS.index(HEALTH_MOTOR)
        value = {k: f.amount() for k, f in active.items() if f.health}  # VALUE, else the kind's default
        ms["temperature"][: len(G1_MOTORS)] = NOMINAL_C
        ms["motorstate"][: len(G1_MOTORS)] = 0
        if faults.HOT in value:
            ms["temperature"][i, 1] = value[faults.HOT]
        if faults.MOTOR_ERROR in value:
            ms["motorstate"][i] = int(value[faults.MOTOR_ERROR])
        imu = s["imu_state"]
        if faults.TILT in value:  # q * (cos(a/2), sin(a/2), 0, 0): the pelvis rolled by a about its own x axis
            a, q = value[faults.TILT], np.array(imu["quaternion"], float)
            mujoco.mju_mulQuat(q, q, np.array([math.cos(a / 2), math.sin(a / 2), 0.0, 0.0]))
            imu["quaternion"] = q
        if faults.SPIN in value:
            imu["gyroscope"][2] += value[faults.SPIN]

    def height_map(self) -> wire.HeightMapMsg:
        """The ground around the pelvis now, on the scanner's grid (what cmr-sim2sim's height map samples,
        without its noise): pelvis z - terrain z at each point (m)."""
        self.env._gather(0)
        b = self.env.base
        rel = b.pos[0, 2] - self.scanner.scan(self.env.terrain, b)[0]
        return wire.HeightMapMsg(int(self.state["tick"]), self.cfg.height_map[2], rel)

    def pelvis_height(self) -> float:
        """m above the terrain below the pelvis (for the flat-ground height map's error)."""
        p = self.data.qpos[self.env.qadr : self.env.qadr + 3]
        return float(p[2] - self.env.terrain.height_at_point(float(p[0]), float(p[1])))


def _window(emu: Emulator, echo):
    """The window and its keys, started: the keyboard becomes the remote (a --remote script is refused
    beside it)."""
    from cmr_deploy.evaluate.gamepad import find
    from cmr_deploy.evaluate.viewer import need_display
    from cmr_deploy.real.emulator.window import Window

    need_display()
    if emu.remote:
        raise CmrError("--viewer: the keyboard is the remote; a --remote script is not used with it")
    emu.remote_keys = KeyRemote(find(emu.cfg.gamepad, echo))
    window = Window(emu, echo)
    window.start()
    return window


def run(cfg: EmulatorConfig, echo=print) -> dict:
    """Serve the emulated G1 on DDS in real time until `duration` (or Ctrl-C, or a die fault)."""
    from cmr_deploy.real.dds.endpoints import Bus
    from cmr_deploy.real.dds.rpc import Server
    from cmr_deploy.real.runtime.motion_control import SERVICE

    emu = Emulator(cfg)
    window = _window(emu, echo) if cfg.viewer else None
    bus = Bus(cfg.interface, cfg.domain)
    out, inp = bus.writer(wire.STATE_TOPIC), bus.reader(wire.CMD_TOPIC)
    service = Server(bus, SERVICE, emu.service.handle)
    maps = bus.writer(wire.HEIGHT_MAP_TOPIC) if cfg.height_map else None
    rng = np.random.default_rng(cfg.seed)
    delayed: deque = deque()
    period = 1.0 / RATE
    echo(f"G1 emulator on {cfg.interface}, domain {cfg.domain}: {cfg.terrain} terrain, mode_machine "
         f"{cfg.mode_machine}, gantry until {cfg.band_s:g} s after the first command with kp > 0; motion control "
         + (f"active (mode '{emu.service.name}': LowCmd overridden until released)" if emu.service.active
            else "released"))
    sent = overruns = 0
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))  # ends as Ctrl-C does
    t0 = time.monotonic()
    k = 0
    try:
        while not cfg.duration or emu.t < cfg.duration:
            got = inp.take()
            if got is not None:
                emu.accept(got[0])
            rec = emu.step()
            t = emu.t
            active = emu.active_faults()
            if faults.DIE in active:
                echo(f"fault: die at {t:.3f} s")
                os._exit(3)
            now = time.monotonic()
            if faults.STOP not in active and not (faults.DROP in active and rng.random() < active[faults.DROP].value):
                data = wire.STATE_LAYOUT.to_cdr(rec)
                if faults.CRC in active:
                    bad = rec.copy()
                    bad["crc"] ^= 0x1
                    data = wire.STATE_LAYOUT.to_cdr(bad)
                if faults.SHORT in active:
                    data = data[: len(data) // 2]
                copies = 2 if faults.DUPLICATE in active else 1
                delay = active[faults.DELAY].value / 1000.0 if faults.DELAY in active else 0.0
                due = now + emu.obs_delay + delay
                delayed.extend([(due, data)] * copies)
            if k % 10 == 0:  # the motion_switcher's requests, every 20 ms
                service.poll()
            if maps is not None and k % 10 == 0 and not {faults.STOP, faults.MAP_STOP} & active.keys():  # 50 Hz
                maps.write_bytes(wire.HEIGHT_MAP_LAYOUT.to_cdr(emu.height_map()))
            while delayed and delayed[0][0] <= now:
                out.write_bytes(delayed.popleft()[1])
                sent += 1
            k += 1
            wait = t0 + k * period - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            else:
                overruns += 1
    except KeyboardInterrupt:
        pass
    finally:
        if window is not None:
            window.close()
    stats = {"steps": k, "sent": sent, "overruns": overruns, **emu.counts, **emu.service.counts}
    if cfg.truth is not None:
        from cmr_deploy.core.fileio import atomic_write_json

        n = min(map(len, emu.truth.values()))  # a SIGTERM between a sample's appends leaves one list longer
        atomic_write_json(cfg.truth, {"stats": stats, **{k: np.asarray(v[:n]).tolist() for k, v in emu.truth.items()}})
    echo("emulator: " + ", ".join(f"{a} {b}" for a, b in stats.items()))
    return stats
