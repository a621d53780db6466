"""Uniform weight averaging ("model soup", Wortsman et al. 2022) of students fine-tuned from one checkpoint.

Two runs of one DAgger stage that differ only in their seed differ in falls as much as any option tried
(experiments/pilots_12dof/README.md). Averaging the weights of several fine-tunes of one checkpoint reduces
that run-to-run spread without training. It works only where the networks stay in one basin of the
loss, which fine-tunes of a common checkpoint do; unrelated runs' hidden units are not aligned, so
their mean has no reason to walk. So the members must share method, architecture, observation
contract and their recipe's stages up to a common checkpoint (the `stages` record every cmr-train run
keeps in its infos).
"""

from __future__ import annotations

import math
from pathlib import Path

import torch

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.fileio import sha256_file
from cmr_deploy.core.portable import portable_infos
from cmr_deploy.learn.nn import checkpoint


def _member(path: Path) -> dict:
    obj = checkpoint.read(path)
    meta = obj.get("cmr")
    if not isinstance(meta, dict) or not isinstance(meta.get("arch"), dict):
        raise CmrError(f"{path}: not a cmr-deploy student checkpoint (no 'cmr.arch' entry)")
    if meta["arch"].get("method") not in ("cmr", "him", "lcp", "naive"):
        raise CmrError(f"{path}: method '{meta['arch'].get('method')}', expected a student (cmr, him, lcp or naive)")
    state = obj.get("model_state_dict")
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise CmrError(f"{path}: 'model_state_dict' is not a dict of tensors")
    for k, v in state.items():
        if not v.is_floating_point() or not bool(torch.isfinite(v).all()):
            raise CmrError(f"{path}: weight '{k}' is not finite floating point")
    infos = obj.get("infos")
    stages = infos.get("stages") if isinstance(infos, dict) else None
    if not isinstance(stages, list) or not stages or not all(isinstance(s, dict) for s in stages):
        raise CmrError(f"{path}: infos carry no 'stages' record (not written by cmr-train), so its lineage is unknown")
    for i, st in enumerate(stages):
        if not _count(st.get("samples", 0)) or not isinstance(st.get("wall_s", 0.0), (int, float)):
            raise CmrError(f"{path}: infos.stages[{i}] has samples {st.get('samples')!r} and wall_s "
                           f"{st.get('wall_s')!r}, expected a count and seconds")
    if not _count(obj.get("iter", 0)):
        raise CmrError(f"{path}: 'iter' is {obj.get('iter')!r}, expected an iteration count")
    return obj


def _count(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


def _common_prefix(lists: list[list]) -> list:
    n = 0
    while all(len(x) > n for x in lists) and all(x[n] == lists[0][n] for x in lists):
        n += 1
    return lists[0][:n]


def _shares(weights: list[float] | None, n: int) -> list[float]:
    if weights is None:
        return [1.0 / n] * n
    if len(weights) != n:
        raise CmrError(f"soup: {len(weights)} weights for {n} checkpoints, expected one per checkpoint")
    if not all(math.isfinite(w) and w > 0 for w in weights):
        raise CmrError(f"soup: weights {weights}, expected finite numbers > 0")
    return [w / sum(weights) for w in weights]


def soup(paths: list[Path], out: Path, command: str, recipe: str | None = None,
         weights: list[float] | None = None) -> dict:
    """Average the weights of `paths` (>= 2 fine-tunes of one checkpoint, or a checkpoint and its
    fine-tunes) into the checkpoint `out`, each member weighted by `weights` (default equal; normalised
    to sum 1: a checkpoint and its fine-tune at (1 - a, a) is WiSE-FT's interpolation, Wortsman et al.
    2022); returns its infos. `command` is recorded as the soup's stage, `recipe` (default: the first
    member's) as its recipe."""
    if len(paths) < 2:
        raise CmrError(f"soup: {len(paths)} checkpoint given, expected 2 or more")
    shares = _shares(weights, len(paths))
    objs = [_member(p) for p in paths]
    sha = [sha256_file(p) for p in paths]
    if len(set(sha)) < len(paths):  # the same file twice, or a copy of it
        raise CmrError("soup: a checkpoint is given twice (it would weigh double)")
    first, where = objs[0], paths[0]
    # compared as read (defaults filled in): a checkpoint written before a field existed equals its fine-tune
    parsed = [checkpoint.load_project(o, str(p)) for p, o in zip(paths, objs)]
    for p, o, (model, contract) in zip(paths[1:], objs[1:], parsed[1:]):
        if model.cfg != parsed[0][0].cfg:
            raise CmrError(f"soup: {p} has another arch than {where}")
        if contract.to_dict() != parsed[0][1].to_dict():
            raise CmrError(f"soup: {p} has another contract than {where}")
        if o["model_state_dict"].keys() != first["model_state_dict"].keys():
            raise CmrError(f"soup: {p} holds other weights than {where}")
    stage_lists = [o["infos"]["stages"] for o in objs]
    prefix = _common_prefix(stage_lists)
    if not prefix:
        raise CmrError("soup: the checkpoints share no training stage (weights of unrelated runs do not average)")
    # the soup: theta = sum_k c_k theta_k over the K members (c_k their normalised weights), tensor by tensor
    state = {k: sum(c * o["model_state_dict"][k] for c, o in zip(shares, objs)) for k in first["model_state_dict"]}
    model, contract = checkpoint.load_project({**first, "model_state_dict": state}, str(out))
    own = [s[len(prefix) :] for s in stage_lists]  # each member's stages after the common checkpoint
    stage = {
        "command": command,
        "samples": sum(st.get("samples", 0) for s in own for st in s),
        "wall_s": round(sum(st.get("wall_s", 0.0) for s in own for st in s), 1),
        "members": [
            {"file": str(p), "sha256": h, "weight": c, "stages": s} for p, h, c, s in zip(paths, sha, shares, own)
        ],
    }
    infos = {
        "method": model.cfg.method,
        "recipe": first["infos"].get("recipe", "") if recipe is None else recipe,
        "command": command,
        "soup_of": [str(p) for p in paths],
        "stages": [*prefix, stage],
        "samples_total": sum(st.get("samples", 0) for st in [*prefix, stage]),
    }
    infos = portable_infos(infos)
    checkpoint.save(out, model, contract, None, max(o.get("iter", 0) for o in objs), infos)
    return infos
