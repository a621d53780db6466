"""The impulse probe (cmr_deploy.study.probe.impulse, what `cmr-sim2sim --probe` runs) on exports, noise
cases II-V, flat ground: the latent's per-step decay while one perturbed frame is in the history (issue #62).

    python experiments/contraction/decay.py EXPORT.onnx ... --seed S [--episodes 8] [--out J]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.study.probe import impulse

CASES = ("II", "III", "IV", "V")


def decays(path: str, seed: int, episodes: int) -> dict:
    """Per noise case: decay_factor (per step), area (steps) and the episodes used."""
    out = {}
    for case in CASES:
        cfg = RunConfig(episodes=episodes, duration=10.0, seed=seed, noise=NoiseConfig.from_case(case))
        q = impulse(path, cfg)
        out[case] = {k: q[k] for k in ("decay_factor", "area", "episodes_used")}
    known = [out[c]["decay_factor"] for c in CASES if out[c]["decay_factor"] is not None]  # None: no episode kept it
    out["worst_decay"] = max(known) if len(known) == len(CASES) else None
    return out


def _f(v, spec: str) -> str:
    return "none" if v is None else format(v, spec)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("exports", nargs="+")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--out")
    a = ap.parse_args()
    res = {"seed": a.seed, "episodes": a.episodes, "policies": {}}
    for p in a.exports:
        r = decays(p, a.seed, a.episodes)
        res["policies"][Path(p).stem] = r
        cells = "  ".join(f"{c} {_f(r[c]['decay_factor'], '.3f')} (area {_f(r[c]['area'], '.2f')})" for c in CASES)
        print(f"{Path(p).stem}: {cells}  worst {_f(r['worst_decay'], '.3f')}", flush=True)
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
