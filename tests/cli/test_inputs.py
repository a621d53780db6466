"""Every bad input: one `error:` line, exit 2, no traceback, no output file.

A catalogue of bad options and files for each CLI, then property-based tests (hypothesis) over CLI
options and contract fields: any input either runs or is refused that way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import ROOT, TEACHER_TOML
from support.helpers import assert_refused, contract_for_tests, invoke, write_contract
from support.onnx_models import linear_policy

from cmr_deploy.cli.export import main as export
from cmr_deploy.cli.report import main as report
from cmr_deploy.cli.sim2sim import main as sim2sim
from cmr_deploy.cli.train import main as train
from cmr_deploy.core import contract as C
from cmr_deploy.core.errors import CmrError


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return linear_policy(tmp_path_factory.mktemp("pol") / "zero.onnx", contract_for_tests())


def teacher_raw() -> dict:
    return json.loads(C.load_toml(TEACHER_TOML).to_json())


# ------------------------------------------------------------------------ cmr-sim2sim catalogue
BAD_OPTIONS = [
    (["--duration", "inf"], "--duration must be finite"),
    (["--duration", "nan"], "--duration must be finite"),
    (["--duration", "0"], "--duration must be in (0, 3600]"),
    (["--duration", "1e9"], "--duration must be in (0, 3600]"),
    (["--resample", "nan"], "--resample"),
    (["--vx", "1", "-1"], "--vx must be LOW HIGH with LOW <= HIGH, found 1 -1"),
    (["--vx", "nan", "1"], "--vx must be finite"),
    (["--vy", "-inf", "0"], "--vy must be finite"),
    (["--yaw", "0", "100"], "--yaw must be in [-5, 5], found 100"),
    (["--vx", "1"], "--vx"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--workers", "-1"], "--workers must be >= 1"),
    (["--episodes", "0"], "--episodes must be >= 1"),
    (["--episodes", "abc"], "--episodes"),
    (["--seeds", "0"], "--seeds must be >= 1"),
    (["--seed", "-1"], "--seed must be >= 0"),
    (["--difficulty", "2"], "--difficulty must be in [0, 1], found 2"),
    (["--difficulty", "nan"], "--difficulty must be finite"),
    (["--commands", "sideways"], "--commands must be one of random, forward, stand, stop, turn, steps, driven, "
                                 "found 'sid"),
    (["--forward-speed", "0"], "--forward-speed must be in (0, 5]"),
    (["--forward-speed", "-1"], "--forward-speed"),
    (["--stand-share", "1.5"], "--stand-share must be in [0, 1]"),
    (["--forward-speed", "inf"], "--forward-speed must be finite"),
    (["--noise-alpha", "-1"], "--noise-alpha must be in [0, 10]"),
    (["--noise-alpha", "nan"], "--noise-alpha must be finite"),
    (["--noise-alpha", "1", "--noise-on", "lidar"], "--noise-on: unknown channel 'lidar'"),
    (["--noise-alpha", "1", "--noise-on", ","], "--noise-on"),
    (["--noise-case", "VI"], "--noise-case"),
    (["--noise-case", "I", "--noise-alpha", "1"], "either --noise-case or --noise-alpha"),
    (["--terrain", "lava"], "unknown terrain 'lava'"),
    (["--ray-address", "auto"], "--ray-address needs --executor ray"),
    (["--bogus"], "--bogus"),
]


@pytest.mark.parametrize("args, needle", BAD_OPTIONS, ids=[" ".join(a) for a, _ in BAD_OPTIONS])
def test_bad_sim2sim_option(policy, tmp_path, args, needle):
    out = tmp_path / "m.json"
    assert_refused(invoke(sim2sim, ["--policy", policy, "--metrics-out", out, *args]), needle)
    assert list(tmp_path.iterdir()) == []


def test_bad_output_paths(policy, tmp_path):
    assert_refused(invoke(sim2sim, ["--policy", policy, "--metrics-out", tmp_path]), "--metrics-out", "is a folder")
    assert_refused(invoke(sim2sim, ["--policy", policy, "--metrics-out", tmp_path / "m.csv"]), "give the JSON path")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert_refused(invoke(sim2sim, ["--policy", policy, "--rrd", blocker / "run.rrd"]), "--rrd", "is not a folder")


def test_bad_policy_files(tmp_path):
    import torch

    ckpt = tmp_path / "policy.pt"
    torch.save({"model_state_dict": {}}, ckpt)
    cases = [
        (tmp_path / "missing.onnx", "policy file not found"),
        (tmp_path, "is a folder"),
        (ckpt, "is a torch checkpoint; export it first: cmr-export"),
    ]
    (tmp_path / "empty.onnx").write_bytes(b"")
    cases.append((tmp_path / "empty.onnx", "is an empty file"))
    for path, needle in cases:
        assert_refused(invoke(sim2sim, ["--policy", path]), needle)


NAN = float("nan")


@pytest.mark.parametrize(
    "field, value, needle",
    [
        ("kp", NAN, "contract: kp[0] must be finite"),
        ("kp", -1.0, "contract: kp[0] must be in [0, inf]"),
        ("kd", "soft", "contract: kd[0] must be a number, found 'soft'"),
        ("default_pos", [0.0], "contract: default_pos has 1 values, expected 29"),
        ("action_scale", 0.0, "contract: action_scale must be in (0, inf]"),
        ("action_clip", -1.0, "contract: action_clip"),
        ("sim_dt", 0.0, "contract: sim_dt must be in [0.0001, 0.05]"),
        ("decimation", 0, "contract: decimation must be >= 1"),
        ("decimation", 2.5, "contract: decimation must be an integer"),
        ("decimation", 100, "sim_dt x decimation = 0.5 s, expected a 20-1000 Hz policy"),
        ("joint_names", [1, 2], "contract: joint_names[0] must be a non-empty string"),
    ],
)
def test_bad_contract_fields_name_the_field(policy, tmp_path, field, value, needle):
    raw = json.loads(contract_for_tests().to_json())
    if isinstance(raw[field], list) and not isinstance(value, list):
        raw[field][0] = value
    else:
        raw[field] = value
    toml = write_contract(tmp_path / "c.toml", raw)
    assert_refused(invoke(sim2sim, ["--policy", policy, "--contract", toml]), "c.toml", needle)


# ------------------------------------------------------------------------ cmr-export: what was given
def test_export_says_what_it_was_given(tmp_path):
    pytest.importorskip("torch")
    import torch

    onnx_file = ROOT / "export" / "cmr_g1_29dof.onnx"
    if not onnx_file.is_file():
        onnx_file = linear_policy(tmp_path / "m.onnx", contract_for_tests())

    class Net(torch.nn.Module):
        def forward(self, x):
            return x * 2

    ts = tmp_path / "policy_ts.pt"
    torch.jit.script(Net()).save(str(ts))
    pick = tmp_path / "plain.pkl"
    import pickle

    pick.write_bytes(pickle.dumps({"a": 1}))
    good = tmp_path / "good.pt"
    torch.save({"model_state_dict": {}}, good)
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(good.read_bytes()[:200])
    plain_zip = tmp_path / "notes.zip"
    with zipfile.ZipFile(plain_zip, "w") as z:
        z.writestr("readme.txt", "hello")
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    (tmp_path / "empty.pt").write_bytes(b"")
    cases = [
        (onnx_file, "is an ONNX model, not a checkpoint"),
        (ts, "a TorchScript archive holds no contract"),
        (pick, "is a plain pickle"),
        (trunc, "is a truncated or corrupt zip archive"),
        (tmp_path, "is a folder"),
        (plain_zip, "is a zip archive that is not a torch file"),
        (text, "is not a file type cmr-deploy reads"),
        (tmp_path / "empty.pt", "is an empty file"),
        (tmp_path / "missing.pt", "checkpoint not found"),
    ]
    for path, needle in cases:
        out = tmp_path / "out" / "x.onnx"
        assert_refused(invoke(export, [path, "-o", out]), needle)
        assert not out.parent.exists()


def test_export_refuses_a_pickle_without_unpickling_it(tmp_path):
    marker = tmp_path / "ran"
    pick = tmp_path / "evil.pkl"
    pick.write_bytes(b"cos\nsystem\n(S'touch " + str(marker).encode() + b"'\ntR.")  # protocol-0 pickle
    assert_refused(invoke(export, [pick]), "is a plain pickle")
    assert not marker.exists()


# ------------------------------------------------------------------------ cmr-report: the schema
@pytest.mark.parametrize(
    "content, needle",
    [
        ("{}", "missing key 'schema_version'"),
        ('{"runs": [{"policy": "x"}]}', "missing key 'schema_version'"),
        ('{"schema_version": 1, "runs": [{"policy": "x"}], "provenance": {}}', "at $.runs[0]: 'terrain' is a required"),
        ('{"schema_version": 1, "runs": [], "provenance": {}}', "at $.runs"),
        ('{"schema_version": 99, "runs": [], "provenance": {}}', "at $.schema_version"),
        ("[1, 2]", "expected a JSON object"),
        ("not json", "not valid JSON"),
    ],
)
def test_report_validates_before_writing(tmp_path, content, needle):
    res = tmp_path / "r.json"
    res.write_text(content)
    out = tmp_path / "rep"
    assert_refused(invoke(report, [res, "-o", out]), "r.json", needle)
    assert not out.exists()


def test_report_names_a_wrong_key_deep_inside(policy, tmp_path):
    res = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", policy, "--episodes", 1, "--duration", 0.1, "--metrics-out", res])
    assert r.exit_code == 0, r.output
    data = json.loads(res.read_text())
    del data["summary"]["joint_power"]["std"]
    res.write_text(json.dumps(data))
    assert_refused(invoke(report, [res, "-o", tmp_path / "rep"]), "$.summary.joint_power", "'std'")
    assert not (tmp_path / "rep").exists()
    assert_refused(invoke(report, [tmp_path / "nope.json"]), "results file not found")
    assert_refused(invoke(report, [res, "--tsne-trajectories", "-1"]), "--tsne-trajectories")


# ------------------------------------------------------------------------ cmr-train
def test_bad_train_options(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for args, *needles in [
        (["--iterations", "0"], "--iterations must be >= 1"),
        (["--minutes", "inf"], "--minutes must be finite"),
        (["--workers", "3", "--envs", "2"], "--envs must be >= --workers"),
        (["--seed", "-3"], "--seed must be >= 0"),
        (["--beta-zero", "2"], "--beta-zero must be in [0, 1]"),
        (["--noise-terms", "dof_vel,imu"], "--noise-terms: unknown term 'imu'"),
        (["--method", "sac"], "--method"),
        (["--out", str(tmp_path)], "--out", "is a folder"),
    ]:
        assert_refused(invoke(train, args), *needles)


# ------------------------------------------------------------------------ property-based
FLOATS = st.one_of(
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e12]),
    st.floats(-10, 10, allow_nan=False),
)
JUNK = st.one_of(
    FLOATS,
    st.integers(-5, 100),
    st.text(max_size=4),
    st.none(),
    st.booleans(),
    st.lists(FLOATS, max_size=3),
    st.dictionaries(st.sampled_from(["x", "rows", "period"]), FLOATS, max_size=2),
)
FIELDS = [
    ("kp",),
    ("kd",),
    ("default_pos",),
    ("joint_names",),
    ("action_joints",),
    ("obs_joints",),
    ("action_scale",),
    ("action_clip",),
    ("sim_dt",),
    ("decimation",),
    ("terms",),
    ("obs_input",),
    ("name",),
    ("version",),
    ("phase",),
    ("phase", "period"),
    ("phase", "offsets"),
    ("phase", "stand_threshold"),
    ("height_map",),
    ("height_map", "rows"),
    ("height_map", "spacing"),
    ("height_map", "clip"),
    ("history",),
    ("history", "length"),
    ("history", "layout"),
    ("history", "terms"),
    ("recurrent",),
    ("terms", 0, "scale"),
    ("terms", 1, "clip"),
    ("kp", 3),
    ("default_pos", 0),
]


def perceptive_raw() -> dict:
    from support.helpers import perceptive_contract

    raw = json.loads(perceptive_contract().to_json())
    raw["phase"] = {"period": 0.8, "offsets": [0.0, 3.14]}
    return raw


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(FIELDS), value=JUNK)
def test_any_contract_field_is_read_or_refused_in_one_line(path, value):
    raw = perceptive_raw()
    node = raw
    for k in path[:-1]:
        node = node[k] if isinstance(node, dict) or isinstance(k, int) else node
    try:
        node[path[-1]] = value
    except (TypeError, IndexError):
        return
    try:
        c = C.from_dict(raw)
    except CmrError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith("contract"), msg
        return
    c.validate()  # what was accepted is a usable contract: its dimensions compute
    assert c.obs_dim > 0


CLI_VALUES = {
    "--duration": st.sampled_from(["0.06", "0.1", "0", "-1", "nan", "inf", "1e9", "x"]),
    "--episodes": st.sampled_from(["1", "2", "0", "-2", "1.5"]),
    "--workers": st.sampled_from(["1", "0", "-1"]),
    "--difficulty": st.sampled_from(["0", "0.5", "1", "1.01", "-0.1", "nan"]),
    "--commands": st.sampled_from(["random", "forward", "Forward", ""]),
    "--forward-speed": st.sampled_from(["0.5", "0", "-0.5", "inf", "6"]),
    "--noise-alpha": st.sampled_from(["0", "1", "3", "-1", "nan", "11"]),
    "--terrain": st.sampled_from(["flat", "uneven", "II", "stairs_up", "lava", ""]),
    "--seed": st.sampled_from(["0", "7", "-1", "1e3"]),
    "--resample": st.sampled_from(["1", "0", "inf"]),
}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    opts=st.dictionaries(st.sampled_from(sorted(CLI_VALUES)), st.just(None), max_size=5).flatmap(
        lambda d: st.fixed_dictionaries({k: CLI_VALUES[k] for k in d})
    ),
    vx=st.sampled_from([None, ("-0.5", "1"), ("1", "-1"), ("nan", "0"), ("0", "9")]),
)
def test_any_cli_options_run_or_exit_2_in_one_line(policy, tmp_path_factory, opts, vx):
    d = tmp_path_factory.mktemp("run")
    out = d / "m.json"
    args = ["--policy", str(policy), "--metrics-out", str(out)]
    opts.setdefault("--duration", "0.06")
    if opts["--duration"] in ("0.06", "0.1"):
        opts.setdefault("--episodes", "1")
    for k, v in opts.items():
        args += [k, v]
    if vx:
        args += ["--vx", *vx]
    r = CliRunner().invoke(sim2sim, args)
    assert r.exit_code in (0, 2), (args, r.exit_code, r.output, r.exception)
    assert isinstance(r.exception, SystemExit | None), (args, r.exception)
    assert "Traceback" not in r.output
    if r.exit_code == 0:
        res = json.loads(out.read_text())
        assert res["schema_version"] == 1 and res["episodes"]
    else:
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), (args, r.stderr)
        assert not out.exists()
    assert {p.name for p in d.iterdir()} <= {"m.json", "m.csv"}  # no temporary or partial files


# ------------------------------------------------------------------------ progress and a real install
@pytest.mark.process
def test_campaign_shows_progress(policy, tmp_path):
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.sim2sim import main; main()"]
    args = ["--policy", policy, "--terrain", "flat", "--terrain", "slope", "--episodes", 2, "--duration", 0.1]
    r = subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "episodes: 4/4 (100%)" in r.stderr and "episodes/min" in r.stderr and "ETA" in r.stderr


@pytest.mark.process
def test_wheel_runs_outside_the_checkout(tmp_path):
    """pip wheel, install into a bare folder, run one short episode from another folder; the wheel holds
    the robot model, the example contracts (the trainers' default teacher contract among them) and
    cmr-verdict's package."""
    import shutil

    src = tmp_path / "src"  # a copy of what the wheel is built from: the build leaves nothing in the checkout
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("cmr_deploy", "robots", "examples/contracts"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    whl = tmp_path / "whl"
    b = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(whl), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert b.returncode == 0, b.stderr
    site = tmp_path / "site"
    wheel = next(whl.glob("cmr_deploy-*.whl"))
    i = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert i.returncode == 0, i.stderr
    policy = linear_policy(tmp_path / "zero.onnx", contract_for_tests())
    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = (
        "import cmr_deploy, sys; from pathlib import Path; "
        f"assert Path(cmr_deploy.__file__).is_relative_to(r'{site}'), cmr_deploy.__file__; "
        "from cmr_deploy.cli.sim2sim import main; sys.argv[0] = 'cmr-sim2sim'; main()"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, "--policy", str(policy), "--episodes", "1", "--duration", "0.2"],
        cwd=run_dir,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "tracking_error_lin" in r.stdout and "cmr_deploy default (g1_29dof.xml)" not in r.stderr
    found = subprocess.run(
        [sys.executable, "-c", "from cmr_deploy.core.robot_file import TEACHER_CONTRACT as t; import "
         "cmr_deploy.study.verdict.run; print(t.is_file(), t.parent.name, t.parent.parent.name)"],
        cwd=run_dir, env=env, capture_output=True, text=True, timeout=120,
    )
    assert found.stdout.split() == ["True", "contracts", "cmr_deploy"], found.stdout + found.stderr
