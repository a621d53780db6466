"""Atomic file writes: a reader sees the old file (or folder) or the complete new one, never half of it.
Every atomic write of the package goes through here: bytes, text or JSON (`atomic_write_*`), and a file or
folder that something else fills (a library, a subprocess, file by file: `AtomicOutput`)."""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
import shutil
import tempfile
from pathlib import Path


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to a temporary file beside `path`, fsync it, then rename over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """`text` as UTF-8, written atomically (`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode())


class AtomicOutput:
    """A temporary name beside `path` for a file or a folder that something else writes (a library, a
    subprocess, file by file), renamed onto `path` when complete. A file's is `.<name>.partial` (removed
    first if a killed run left it); a folder's is a new `.<name>.*.partial` folder, with the usual
    permissions. `commit()` renames it onto `path`, `discard()` removes it. As a context manager it gives
    the temporary path, commits when the block ends and discards when the block or the commit raises."""

    def __init__(self, path: str | os.PathLike, folder: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if folder:
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent))
            os.chmod(self.tmp, 0o777 & ~_umask())  # mkdtemp makes 0700; give the usual permissions
        else:
            self.tmp = self.path.with_name(f".{self.path.name}.partial")
            self.tmp.unlink(missing_ok=True)

    def commit(self) -> None:
        os.replace(self.tmp, self.path)

    def discard(self) -> None:
        if self.tmp.is_dir() and not self.tmp.is_symlink():
            shutil.rmtree(self.tmp, ignore_errors=True)
        else:
            self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> Path:
        return self.tmp

    def __exit__(self, kind, value, tb) -> None:
        if kind is not None:
            self.discard()
            return
        try:
            self.commit()
        except BaseException:
            self.discard()
            raise


NULL_REASON = "_null_reason"  # the sibling key that says why a value is null: "<key>_null_reason"


def _non_finite(v: object) -> str | None:
    """What a non-finite number is, in words; None for anything else (finite numbers, other values)."""
    if isinstance(v, numbers.Real) and not isinstance(v, numbers.Integral) and not math.isfinite(float(v)):
        return "NaN: not defined here" if math.isnan(float(v)) else f"{float(v)}: unbounded"
    return None


def finite(obj: object) -> object:
    """A copy of `obj` that strict JSON holds: each NaN or infinity becomes None (null) and, in a table,
    a sibling key "<key>_null_reason" says what it was (unless the table gives its own reason); numpy
    scalars become Python numbers."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out[k] = finite(v)
            why = _non_finite(v) or (_list_reason(v) if isinstance(v, list | tuple) else None)
            if why and f"{k}{NULL_REASON}" not in obj:
                out[f"{k}{NULL_REASON}"] = why
        return out
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    if _non_finite(obj):
        return None
    if isinstance(obj, numbers.Real) and not isinstance(obj, bool | int | float):  # numpy's scalars
        return obj.item() if hasattr(obj, "item") else float(obj)
    return obj


def _list_reason(values: list | tuple) -> str | None:
    bad = [why for why in map(_non_finite, values) if why]
    return f"{len(bad)} of {len(values)} null ({bad[0]})" if bad else None


def strict_json(obj: object, indent: int | None = 2, default=None) -> str:
    """`obj` as strict JSON (RFC 8259: no NaN or Infinity tokens): `finite` first, then allow_nan=False."""
    if default is not None:  # values json cannot write, as `default` makes them, before `finite` sees them
        obj = json.loads(json.dumps(obj, default=default))
    return json.dumps(finite(obj), indent=indent, sort_keys=False, allow_nan=False)


def atomic_write_json(path: str | os.PathLike, obj: object) -> None:
    """Serialize `obj` as indented strict JSON (`strict_json`) and write it atomically."""
    atomic_write_text(path, strict_json(obj) + "\n")


def sha256_file(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_json(path: str | os.PathLike, what: str) -> object:
    """A JSON file's content; one line naming `what` and the problem when it is missing or not JSON."""
    import json
    from pathlib import Path

    from cmr_deploy.core.errors import CmrError, one_line

    path = Path(path)
    if not path.is_file():
        raise CmrError(f"{what} {path}: {'is a folder' if path.is_dir() else 'no such file'}, expected a JSON file")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CmrError(f"{what} {path}: not valid JSON ({one_line(e, 120)})") from None
