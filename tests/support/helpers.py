"""What the tests share: contracts (the teacher's fixture, a perceptive one with a height map), a tiny
TOML writer for contracts, ways to run the console scripts and check their one-line refusals, and a
virtual display for MuJoCo's window (Xvfb) with key presses (xdotool) and screenshots."""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys

import numpy as np
import yaml
from click.testing import CliRunner

from cmr_deploy.core import contract as C
from cmr_deploy.core.g1 import G1_MOTORS
from support import TEACHER_TOML


def contract_for_tests():
    raw = json.loads(C.load_toml(TEACHER_TOML).to_json())
    raw["obs_input"] = "obs"
    return C.from_dict(raw)


def perceptive_contract():
    raw = json.loads(contract_for_tests().to_json())
    raw["terms"] = [
        {"name": "command"},
        {"name": "base_ang_vel", "scale": 0.25},
        {"name": "projected_gravity"},
        {"name": "dof_pos"},
        {"name": "dof_vel", "scale": 0.05},
        {"name": "height_map"},
        {"name": "last_action"},
        {"name": "history"},
    ]
    raw["height_map"] = {"rows": 15, "cols": 15, "spacing": 0.1, "offset": 0.5}
    raw["history"] = {"length": 3, "terms": [{"name": "base_ang_vel"}, {"name": "dof_pos"}]}
    raw.pop("phase")
    return C.from_dict(raw)


def run_cli(*args, timeout=120):
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.sim2sim import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def invoke(cmd, args):
    return CliRunner().invoke(cmd, [str(a) for a in args])


def assert_refused(r, *needles):
    """Exit 2, exactly one line on stderr starting with `error:`, naming each needle; no traceback."""
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    assert isinstance(r.exception, SystemExit), r.exception
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.output
    for n in needles:
        assert n in lines[0], lines[0]


def write_contract(path, raw: dict):
    """A contract file in JSON-compatible TOML (tomllib reads what we write with a tiny writer)."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {val(x)}" for k, x in v.items() if x is not None) + "}"
        return json.dumps(v)

    path.write_text("\n".join(f"{k} = {val(v)}" for k, v in raw.items() if v is not None) + "\n")
    return path


def run_verdict(*args, env=None, timeout=900):
    """cmr-verdict in a process of its own (its worker pool ends with it)."""
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.verdict import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})})


# unitree_rl_lab's deploy.yaml, as its export_deploy_cfg writes one
ISAAC = {"base_ang_vel": "base_ang_vel", "projected_gravity": "projected_gravity", "command": "velocity_commands",
         "dof_pos": "joint_pos_rel", "dof_vel": "joint_vel_rel", "last_action": "last_action"}
RANGES = {"lin_vel_x": [-0.5, 1.0], "lin_vel_y": [-0.3, 0.3], "ang_vel_z": [-0.2, 0.2], "heading": None}


def deploy_yaml(c: C.PolicyContract) -> dict:
    """What unitree_rl_lab's export_deploy_cfg writes for a policy with this contract."""
    ids = [G1_MOTORS.index(j) for j in c.joint_names]
    stiffness, damping = np.zeros(len(G1_MOTORS)), np.zeros(len(G1_MOTORS))
    stiffness[ids], damping[ids] = c.kp, c.kd
    n = len(c.joint_names)
    hist = c.history
    terms = hist.terms if hist else c.terms
    obs = {}
    for t in terms:
        dim = c.term_dim(t.name)
        scale = t.scale if isinstance(t.scale, list) else [float(t.scale)] * dim
        params = {"command_name": "base_velocity"} if t.name == "command" else {}
        obs[ISAAC[t.name]] = {
            "params": params,
            "clip": None,
            "scale": scale,
            "history_length": hist.length if hist else 1,
        }
    return {
        "joint_ids_map": ids,
        "step_dt": c.control_dt,
        "stiffness": stiffness.tolist(),
        "damping": damping.tolist(),
        "default_joint_pos": list(c.default_pos),
        "commands": {"base_velocity": {"ranges": dict(RANGES)}},
        "actions": {
            "JointPositionAction": {
                "clip": None,
                "joint_names": [".*"],
                "scale": [float(c.action_scale)] * n,
                "offset": list(c.default_pos),
                "joint_ids": slice(None, None, None),
            }
        },
        "observations": obs,
    }


def write_yaml(path, cfg: dict):
    # as the frameworks dump: yaml.dump(cfg, default_flow_style=None, sort_keys=False) (python tags included)
    path.write_text(yaml.dump(cfg, default_flow_style=None, sort_keys=False))
    return path


# ---------------------------------------------------------------- a display for MuJoCo's window (Xvfb, xdotool)
@contextlib.contextmanager
def xvfb():
    """A virtual X display of the caller's own (Xvfb picks a free number): its name, ':N'; stopped afterwards."""
    import os
    import shutil
    import subprocess

    from support import need

    need(shutil.which("Xvfb") is not None and shutil.which("xdotool") is not None,
         "no Xvfb or xdotool (tools/install_display.sh)")
    r, w = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
                              pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    try:
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


def window(disp: str, timeout: float = 90.0) -> str:
    """The id of MuJoCo's window on display `disp`, once it is there."""
    import os
    import subprocess
    import time

    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        r = subprocess.run(["xdotool", "search", "--name", "MuJoCo"], capture_output=True, text=True,
                           env={**os.environ, "DISPLAY": disp})
        if r.stdout.strip():
            return r.stdout.split()[0]
        time.sleep(0.3)
    raise AssertionError("MuJoCo's window never appeared")


def keys(disp: str, win: str, *names: str) -> None:
    """xdotool key presses to the window, 0.1 s apart."""
    import os
    import subprocess
    import time

    for k in names:
        subprocess.run(["xdotool", "key", "--window", win, k], env={**os.environ, "DISPLAY": disp}, check=True)
        time.sleep(0.1)


def screenshot(disp: str):
    """The display's pixels, (H, W, 3) uint8."""
    import numpy as np
    from PIL import ImageGrab

    return np.asarray(ImageGrab.grab(xdisplay=disp))
