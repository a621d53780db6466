"""Metric regression for the shipped policies: a short fixed evaluation compared with a committed baseline.

The evaluation: 8 episodes x 10 s, seed 0, noise case I, flat and uneven terrain. On one machine
the numbers are bit-identical. But a legged rollout is chaotic: a rounding-level change anywhere (a
library version, another CPU, an algebraically equal formula) gives each episode a different
trajectory, so an episode mean moves by about its standard error. A metric therefore passes when

    |mean - baseline_mean| <= atol + max(rtol * |baseline_mean|, Z * sqrt(2) * baseline_std / sqrt(n))

(the difference of two n-episode means of the same policy has standard deviation sqrt(2) std / sqrt(n);
Z = 4); falls may differ by one episode. Calibrated with rounding-level perturbations (kp x (1 + 1e-12
... 3e-11)): the continuous metrics moved by at most 0.4 of their tolerance. A changed policy weight
or PD gain moves the metrics well past it (tests show it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.paths import REPO
from cmr_deploy.evaluate.sim2sim import RunConfig, evaluate
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.noise import NoiseConfig

BASELINE_FILE = REPO / "tests" / "study" / "regression" / "baselines.json"
# at 29 DOF CMR and one baseline; at 12 DOF (the locked-joint path) all four shipped students
POLICIES = ("cmr_g1_29dof", "naive_g1_29dof", "cmr_g1_12dof", "him_g1_12dof", "lcp_g1_12dof", "naive_g1_12dof")
TERRAINS = ("flat", "uneven")
EPISODES, DURATION = 8, 10.0
Z = 4.0  # standard errors of the difference of two means
# metric: (rtol, atol); the statistical term above is added to rtol's
TOLERANCES = {
    "tracking_error": (0.05, 0.005),
    "tracking_error_lin": (0.05, 0.005),
    "joint_power": (0.05, 0.5),
    "dof_vel": (0.05, 0.2),
    "action_rate": (0.05, 0.002),
    "distance": (0.10, 0.05),
    # falls are rare events: one episode in EPISODES may flip either way (a rounding-level change to
    # kp made one of eight uneven-terrain episodes of the CMR export fall at 9.99 s, in calibration)
    "fall_rate": (0.0, 1.0 / EPISODES + 1e-9),
    "episode_length": (0.0, DURATION / EPISODES + 1e-9),
}


@dataclass
class Check:
    key: str
    metric: str
    value: float
    baseline: float
    ok: bool

    def line(self) -> str:
        mark = "ok  " if self.ok else "FAIL"
        return f"{mark} {self.key:<32} {self.metric:<20} {self.value:12.5g} baseline {self.baseline:12.5g}"


def fixed_evaluation(policy: OnnxPolicy) -> dict[str, dict[str, dict[str, float]]]:
    """{terrain: {metric: {"mean", "std"}}} of the fixed evaluation (std over its episodes)."""
    out = {}
    for terrain in TERRAINS:
        cfg = RunConfig(
            episodes=EPISODES,
            duration=DURATION,
            seed=0,
            terrain=terrain,
            difficulty=0.5,
            noise=NoiseConfig.from_case("I"),
        )
        res = evaluate(policy, cfg)
        out[terrain] = {k: dict(res["summary"][k]) for k in TOLERANCES}
    return out


def tolerance(metric: str, ref: dict[str, float]) -> float:
    """Allowed |mean - baseline mean| for one metric (see the module docstring)."""
    rtol, atol = TOLERANCES[metric]
    return atol + max(rtol * abs(ref["mean"]), Z * (2.0 / EPISODES) ** 0.5 * ref["std"])


def evaluate_shipped(export_dir: Path = REPO / "export") -> dict[str, dict[str, dict[str, float]]]:
    """{policy: {terrain: {metric: mean}}} for the shipped exported policies."""
    out = {}
    for name in POLICIES:
        path = export_dir / f"{name}.onnx"
        if not path.is_file():
            raise CmrError(f"shipped policy missing: {path}")
        out[name] = fixed_evaluation(OnnxPolicy(path))
    return out


def compare(current: dict, baseline: dict) -> list[Check]:
    """Every (policy, terrain, metric) of the baseline checked against the current numbers."""
    checks = []
    for pol, terrains in baseline.items():
        for terrain, metrics in terrains.items():
            for metric, ref in metrics.items():
                if not isinstance(ref, dict):  # a baseline file from before std was kept
                    ref = {"mean": float(ref), "std": 0.0}
                val = current.get(pol, {}).get(terrain, {}).get(metric, {}).get("mean", float("nan"))
                ok = abs(val - ref["mean"]) <= tolerance(metric, ref)
                checks.append(Check(f"{pol}/{terrain}", metric, val, ref["mean"], bool(ok)))
    return checks


def load_baseline(path: Path = BASELINE_FILE) -> dict:
    if not path.is_file():
        raise CmrError(f"no regression baseline at {path}; run tools/update_baselines.py")
    return json.loads(path.read_text())["metrics"]
