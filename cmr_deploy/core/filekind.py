"""What a policy or checkpoint file is, told from its bytes before anything is unpickled or loaded."""

from __future__ import annotations

import zipfile
from pathlib import Path

KINDS = {
    "missing": "not found",
    "folder": "a folder, not a file",
    "empty": "an empty file",
    "onnx": "an ONNX model",
    "torchscript": "a TorchScript archive",
    "checkpoint": "a torch checkpoint",
    "pickle": "a plain pickle (or a torch file older than 1.6)",
    "bad-zip": "a truncated or corrupt zip archive",
    "zip": "a zip archive that is not a torch file",
    "unknown": "not a file type cmr-deploy reads",
}


def _is_onnx(path: Path) -> bool:
    """An ONNX ModelProto: protobuf starting with field 1 (ir_version, varint), parsing with a graph."""
    with open(path, "rb") as f:
        if f.read(1) != b"\x08":
            return False
    try:
        import onnx

        m = onnx.load_model(str(path), load_external_data=False)
    except Exception:
        return False
    return m.ir_version > 0 and len(m.graph.node) > 0


def sniff(path: str | Path) -> str:
    """One of KINDS' keys."""
    path = Path(path)
    if path.is_dir():
        return "folder"
    if not path.is_file():
        return "missing"
    with open(path, "rb") as f:
        head = f.read(4)
    if not head:
        return "empty"
    if head.startswith(b"PK\x03\x04") or head.startswith(b"PK\x05\x06"):
        try:  # the central directory is at the end: a truncated archive has none (its data is read later)
            with zipfile.ZipFile(path) as z:
                names = z.namelist()
        except (zipfile.BadZipFile, OSError, EOFError, ValueError):
            return "bad-zip"
        parts = [n.split("/", 1)[1] if "/" in n else n for n in names]
        if any(p.startswith("code/") or p == "constants.pkl" for p in parts):
            return "torchscript"
        if "data.pkl" in parts:
            return "checkpoint"
        return "zip"
    if head[:1] == b"\x80" or head[:1] in (b"(", b"]", b"}", b"c"):  # pickle protocol 2+ or 0/1 opcodes
        return "pickle"
    if _is_onnx(path):
        return "onnx"
    return "unknown"


def describe(path: str | Path) -> str:
    """`path` and what it is, for messages."""
    return f"{path} is {KINDS[sniff(path)]}"
