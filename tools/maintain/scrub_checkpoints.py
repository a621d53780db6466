"""Rewrite the shipped checkpoints' `infos` without paths of the machine that trained them (weights,
optimizer state and contract untouched), and the exports' `cmr_checkpoint_sha256` to match.

    python tools/maintain/scrub_checkpoints.py [--check]

--check only reports whether any shipped checkpoint still holds an absolute path (exit 1 if so).
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import onnx
import torch

from cmr_deploy.core.fileio import atomic_write_bytes, sha256_file
from cmr_deploy.core.portable import absolute_paths, portable_infos

ROOT = Path(__file__).resolve().parents[2]


def main() -> int:
    check = "--check" in sys.argv
    bad = 0
    for ckpt in sorted((ROOT / "checkpoints").glob("*_g1_29dof.pt")):
        obj = torch.load(ckpt, map_location="cpu", weights_only=True)
        found = absolute_paths(obj["infos"])
        print(f"{ckpt.name}: {len(found)} absolute paths" + (f" (e.g. {found[0]})" if found else ""))
        bad += bool(found)
        if check or not found:
            continue
        obj["infos"] = portable_infos(obj["infos"])
        buf = io.BytesIO()
        torch.save(obj, buf)
        atomic_write_bytes(ckpt, buf.getvalue())
        again = torch.load(ckpt, map_location="cpu", weights_only=True)
        for k, v in obj["model_state_dict"].items():
            assert torch.equal(v, again["model_state_dict"][k]), k
        onnx_path = ROOT / "export" / ckpt.with_suffix(".onnx").name
        if onnx_path.is_file():
            model = onnx.load(onnx_path)
            for p in model.metadata_props:
                if p.key == "cmr_checkpoint_sha256":
                    p.value = sha256_file(ckpt)
            atomic_write_bytes(onnx_path, model.SerializeToString())
            print(f"  {onnx_path.name}: cmr_checkpoint_sha256 updated")
    return int(check and bad > 0)


if __name__ == "__main__":
    sys.exit(main())
