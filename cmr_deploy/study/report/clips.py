"""cmr-report's table for motion clips: one row per clip results file (cmr-sim2sim --metrics-out on a motion
policy, `"kind": "motion"`), its setting and its tracking figures as mean +- standard error over episodes."""

from __future__ import annotations

from pathlib import Path

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.fileio import atomic_write_text

KIND = "motion"
FIGURES = (("joint_pos_error_rad", "joint error (rad)"), ("anchor_height_error_m", "anchor height, max (m)"),
           ("anchor_xy_error_m", "drift (m)"), ("anchor_orientation_error_rad", "orientation (rad)"),
           ("mpjpe_m", "MPJPE (m)"), ("mpjpe_root_relative_m", "MPJPE from the anchor (m)"),
           ("joint_power_w", "joint power (W)"))


def check(res: dict, where: str) -> dict:
    """A clip results file's fields the table reads, or one line naming the first missing."""
    need = {"policy": str, "framework": (str, type(None)), "frames": int, "clip_frames": int, "control_dt": float,
            "summary": dict, "terrain": dict}
    for k, t in need.items():
        if not isinstance(res.get(k), t):
            raise CmrError(f"{where}: a motion results file without its '{k}' ({t if isinstance(t, type) else t[0]})")
    s = res["summary"]
    for k in ("episodes", "completed", "success"):
        if not isinstance(s.get(k), int):
            raise CmrError(f"{where}: a motion results file without summary.{k}")
    return res


def _cell(stat: dict | None) -> str:
    if not stat or stat.get("mean") is None:
        return "-"
    return f"{stat['mean']:.3f} ± {stat['se']:.3f}" if stat.get("se") else f"{stat['mean']:.3f}"


def _setting(r: dict) -> str:
    t = r["terrain"]
    noise = (r.get("noise") or {}).get("case") or "none"
    gap = ", ".join(f"{k}={v:g}" for k, v in (r.get("perturb_changed") or {}).items())
    return f"{t.get('name')} d{t.get('difficulty', 0):g}, noise {noise}" + (f", {gap}" if gap else "")


def table(clips: list[dict]) -> str:
    """The markdown table of every clip run."""
    head = ["policy", "format", "setting", "played (s)", "completed", "success", *(label for _, label in FIGURES)]
    lines = ["### Motion clips", "", "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for r in clips:
        s = r["summary"]
        cells = [r["policy"], r["framework"] or "-", _setting(r), f"{r['frames'] * r['control_dt']:.1f}",
                 f"{s['completed']}/{s['episodes']}", f"{s['success']}/{s['episodes']}",
                 *(_cell(s.get(k)) for k, _ in FIGURES)]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Mean ± standard error over episodes; success: completed, the anchor's height within 0.25 m of the "
              "reference's throughout (docs/motion.md)."]
    return "\n".join(lines) + "\n"


def write(clips: list[dict], out: Path) -> Path | None:
    if not clips:
        return None
    p = out / "clips.md"
    atomic_write_text(p, table(clips))
    return p
