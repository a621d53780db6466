"""Every shape of results file cmr-sim2sim writes (a single run of the shipped 29- and 12-DOF policies, of a
policy given a TOML contract or a deploy config; a campaign; a forward sweep over difficulties; a
reality-gap sweep, which the envelope reads; the contraction probe), written by the real command and read
by cmr-report, which validates it against the schema before it writes anything.

The default suite reads each shape with the t-SNE off (fast), and reads on cmr-report's defaults (the
t-SNE on, which reruns each latent policy with the contract its results record) the single run that
broke (issue #52) and the deploy-config run; the slow suite reads every shape on the defaults."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from support import ROOT, TEACHER_TOML
from support.helpers import deploy_yaml, run_cli, write_yaml
from support.onnx_models import linear_policy

from cmr_deploy.core import contract as C

pytest.importorskip("matplotlib")

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
CMR12 = ROOT / "export" / "cmr_g1_12dof.onnx"
HIM = ROOT / "export" / "him_g1_29dof.onnx"
ISAAC = ROOT / "examples" / "contracts" / "isaaclab_g1_29dof_history.toml"
SHORT = ("--episodes", 1, "--duration", 0.5)
SHAPES = {
    "single": ("--policy", CMR, *SHORT),
    "single-12dof": ("--policy", CMR12, "--noise-case", "I", *SHORT),
    "single-case": ("--policy", CMR, "--noise-case", "I", *SHORT),
    "single-contract": ("--policy", "TEACHER", "--contract", TEACHER_TOML, *SHORT),
    "single-deploy": ("--policy", "LINEAR", "--contract", "DEPLOY", *SHORT),
    "campaign": ("--policy", CMR, "--policy", HIM, "--terrain", "flat", "--terrain", "uneven", "--noise-case", "I",
                 "--workers", 2, *SHORT),
    "campaign-contract": ("--policy", "TEACHER", "--contract", TEACHER_TOML, "--terrain", "flat", "--terrain",
                          "uneven", *SHORT),
    "forward-sweep": ("--policy", CMR, "--commands", "forward", "--terrain", "stairs_up", "--difficulty", 0,
                      "--difficulty", 1, *SHORT),
    "gap-sweep": ("--policy", CMR, "--sweep", "kp_scale=0.8,1.2", "--noise-case", "I", *SHORT),
    "probe": ("--policy", CMR, "--policy", HIM, "--noise-case", "I", "--probe", *SHORT),
}
DEFAULT_IN_DEFAULT_SUITE = ("single", "single-deploy")


def _results(tmp_path, shape: str, request):
    """Run cmr-sim2sim for `shape` in tmp_path (the folder a user would run it in); the results file."""

    def arg(a):
        if a == "TEACHER":
            return request.getfixturevalue("teacher_onnx")
        if a == "DEPLOY":
            return write_yaml(tmp_path / "deploy.yaml", deploy_yaml(C.load_toml(ISAAC)))
        if a == "LINEAR":  # a policy without a contract in its metadata: the deploy config gives it
            return linear_policy(tmp_path / "lin.onnx", None, obs_dim=C.load_toml(ISAAC).obs_dim, act_dim=29,
                                 output="actions")
        return a

    out = tmp_path / "r.json"
    r = run_cli(*[arg(a) for a in SHAPES[shape]], "--metrics-out", out, timeout=300)
    assert r.returncode == 0, r.stderr
    return out


def _report(results, rep, *options):
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.report import main; main()", str(results), "-o", str(rep),
           *map(str, options)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)


@pytest.mark.process
@pytest.mark.parametrize("shape", list(SHAPES))
def test_cmr_report_reads_every_shape(tmp_path, shape, request):
    out = _results(tmp_path, shape, request)
    r = _report(out, tmp_path / "rep", "--tsne-trajectories", 0)
    assert r.returncode == 0, r.stderr
    assert list((tmp_path / "rep").glob("*.md")), list((tmp_path / "rep").iterdir())


def _defaults(tmp_path, shape, request):
    out = _results(tmp_path, shape, request)
    r = _report(out, tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("Traceback") == 0
    prov = json.loads(out.read_text())["provenance"]
    src = prov["contract_source"]
    if "--contract" in SHAPES[shape]:
        assert src["file"] and src["kind"] != "ONNX metadata", src
    else:
        assert src == {"file": None, "kind": "ONNX metadata"}
    if "runs" not in json.loads(out.read_text()):  # a single run records the contract's content apart
        assert isinstance(prov["contract"], dict) and prov["contract"]["joint_names"]
    made = {p.name for p in (tmp_path / "rep").iterdir()}
    latent = any(s in SHAPES[shape] for s in (CMR, CMR12, HIM)) and "--commands" not in SHAPES[shape]
    assert ("latent_tsne.png" in made) == latent, made  # the t-SNE reran each latent policy of random runs
    return made


@pytest.mark.process
@pytest.mark.parametrize("shape", DEFAULT_IN_DEFAULT_SUITE)
def test_cmr_report_on_its_defaults(tmp_path, shape, request):
    _defaults(tmp_path, shape, request)


@pytest.mark.process
@pytest.mark.slow
@pytest.mark.parametrize("shape", [s for s in SHAPES if s not in DEFAULT_IN_DEFAULT_SUITE])
def test_cmr_report_on_its_defaults_every_shape(tmp_path, shape, request):
    made = _defaults(tmp_path, shape, request)
    if shape == "gap-sweep":
        assert any(m.startswith("envelope") for m in made), made


def test_contract_file_reads_every_provenance():
    """The report's reader of where a contract came from, on today's files and on those written before
    `contract_source` (a campaign's file under `contract`, a single run's content there)."""
    from cmr_deploy.evaluate.provenance import contract_file

    assert (
        contract_file({"contract_source": {"file": "deploy.yaml", "kind": "x"}, "contract": {"a": 1}}) == "deploy.yaml"
    )
    assert contract_file({"contract_source": {"file": None, "kind": "ONNX metadata"}}) is None
    assert contract_file({"contract": "tests/fixtures/t.toml"}) == "tests/fixtures/t.toml"
    assert contract_file({"contract": {"joint_names": ["a"]}}) is None
    assert contract_file({}) is None
