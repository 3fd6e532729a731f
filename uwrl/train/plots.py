"""Learning curves (success rate, return, max-Q vs frames) as one PNG."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

# (eval key, train key or None, label); a panel is drawn when the run logged its keys
PANELS = (("eval/success_rate", "train/success_rate", "success rate"),
          ("eval/mean_return", "train/episode_return", "return"),
          ("eval/mean_max_q", None, "mean max Q"),
          ("eval/final_distance", None, "final distance to goal (m)"),
          ("eval/distance_made_good", None, "distance made good (m)"),
          ("train/stage_beta", None, "curriculum beta (m)"),
          ("val/abs_rel", None, "val depth ARD (abs_rel)"),           # trainer=perception
          ("val/a1", None, "val depth delta < 1.25"),
          ("val/transmission_mae", None, "val transmission MAE"))


def plot_curves(history: list[dict], path: Path, title: str = "", settings: dict | None = None) -> None:
    panels = [p for p in PANELS if any(p[0] in r for r in history)] or list(PANELS[:1])
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2), squeeze=False)
    axes = axes[0]
    for ax, (key, train_key, label) in zip(axes, panels):
        rows = [r for r in history if key in r]
        ax.plot([r["frames"] for r in rows], [r[key] for r in rows], marker="o", ms=3, label="eval (val seeds)")
        trows = [r for r in history if train_key in r] if train_key else []
        if trows:
            ax.plot([r["frames"] for r in trows], [r[train_key] for r in trows], alpha=0.5, label="train (last 100 episodes)")
        ax.set_xlabel("frames")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    if settings:
        title += "\n" + ", ".join(f"{k}={v}" for k, v in settings.items())
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
