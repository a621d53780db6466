"""Issue #62, item 4: the curve. Impulse decay per step (the worst of noise cases II-V, seed 11) against
the contraction term's weight lambda, for every pilot (29 and 12 DOF, kappa 0.1 and 0.5, 400 and 1200
iterations), beside the bar (0.5) and the shipped students; and, for the pilots judged by rule v3 on the
tuning seeds, the decay against the walking's worst random-command metric (standard errors of today's
mean; the rule's bound is 2). Reads the committed JSON files; writes curve.png beside them.

    python experiments/contraction/curve.py
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).parent
# pilot -> (DOF, lambda, kappa, iterations): experiments/contraction/README.md's table
PILOTS = {
    "p3_ratio_l005": (29, 0.05, 0.1, 400), "p4_ratio_l05": (29, 0.5, 0.1, 400), "p5_ratio_l5": (29, 5, 0.1, 400),
    "p6_ratio_l50": (29, 50, 0.1, 400), "p7_ratio_l500": (29, 500, 0.1, 400),
    "p8_12_ratio_l50": (12, 50, 0.1, 400), "p9_12_ratio_l500": (12, 500, 0.1, 400),
    "p10_ratio_l50_long": (29, 50, 0.1, 1200), "p11_ratio_l100_long": (29, 100, 0.1, 1200),
    "p12_12_ratio_l500_long": (12, 500, 0.1, 1200), "p13_ratio_l100_k05_long": (29, 100, 0.5, 1200),
}
JUDGED = {"p6_ratio_l50": "standing_p6_ratio_l50_tuning.json", "p10_ratio_l50_long":
          "standing_p10_ratio_l50_long_tuning.json", "p11_ratio_l100_long": "standing_p11_ratio_l100_long_tuning.json",
          "p13_ratio_l100_k05_long": "standing_p13_ratio_l100_k05_long_tuning.json"}
CASES = ("II", "III", "IV", "V")


def worst_decay(entry: dict) -> float:
    """The largest impulse decay factor per step over noise cases II-V (the bar asks <= 0.5 in each); an
    entry holds the cases, or (decay.py's later form) one policy under "policies" that does."""
    if "policies" in entry:
        (entry,) = entry["policies"].values()
    return max(entry[c]["decay_factor"] for c in CASES)


def worst_shift(path: Path) -> tuple[float, str]:
    """The worst random-command metric of a rule-v3 acceptance file, in standard errors of today's mean."""
    row = json.loads(path.read_text())["rows"][0]
    return max((m["shift_today_se"], f"{t} {k}") for t, v in row["random"].items() for k, m in v["metrics"].items())


def main() -> None:
    decay = json.loads((HERE / "decay_pilots_seed11.json").read_text())
    shipped = json.loads((HERE / "decay_shipped_seed11.json").read_text())["policies"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, (dof, lam, kappa, iters) in PILOTS.items():
        a.scatter(lam, worst_decay(decay[name]), marker="o" if dof == 29 else "s", s=60 if iters == 1200 else 25,
                  facecolors="none" if kappa == 0.5 else ("C0" if dof == 29 else "C1"),
                  edgecolors="C0" if dof == 29 else "C1")
    for key, colour in (("cmr_g1_29dof", "C0"), ("cmr_g1_12dof", "C1")):
        a.axhline(worst_decay(shipped[key]), color=colour, ls=":", lw=1)
    a.axhline(0.5, color="k", lw=1)
    a.set(xscale="log", xlabel="lambda (the term's weight)", ylabel="impulse decay per step, worst of II-V",
          title="decay against the weight (seed 11; large: 1200 iterations)", ylim=(0.4, 1.0))
    a.text(40, 0.47, "the bar: 0.5", fontsize=8)
    a.scatter([], [], marker="o", color="C0", label="29 DOF")
    a.scatter([], [], marker="s", color="C1", label="12 DOF")
    a.scatter([], [], marker="o", s=60, facecolors="none", edgecolors="C0", label="kappa 0.5")
    a.plot([], [], ":", color="grey", label="shipped (29, 12)")
    a.legend(fontsize=8, loc="lower left")
    for name, file in JUDGED.items():
        shift, what = worst_shift(HERE / file)
        b.scatter(worst_decay(decay[name]), shift, color="C0", s=60 if PILOTS[name][3] == 1200 else 25)
        b.annotate(f"{name.split('_')[0]}: {what}", (worst_decay(decay[name]), shift), fontsize=7,
                   xytext=(4, 4), textcoords="offset points")
    b.axhline(2.0, color="k", lw=1)
    b.axvline(0.5, color="k", lw=1, ls="--")
    b.set(xlabel="impulse decay per step, worst of II-V", ylabel="worst random-command metric (se of today's mean)",
          title="what the walking pays (rule v3, tuning seeds 5, 6, 5)", xlim=(0.45, 1.0))
    b.text(0.46, 2.3, "rule v3's bound", fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "curve.png", dpi=110)


if __name__ == "__main__":
    main()
