"""The same obstacle-field view in every water preset, before and after issue 17's water column.

    python -m uwrl.reports.water_panel [--out docs/water_panel.png] [--before-commit 3f4d11d]

Left column ("before"): the old model, I = J t + A (1 - t) on display (sRGB) values with the old
presets' beta (Jerlov's K_d) and veiling light A, read from git at ``--before-commit`` (the commit
that last shipped them). Right column ("after"): :func:`uwrl.sim.optics.underwater` with
``conf/water/<name>.yaml`` as they are now (revised model, linear light, depth dimming). One clean
render (TinyRenderer, 416x128, scene seed 7 of the obstacle closed-loop density, textured, the
vehicle at 2.5 m looking along the field) feeds every panel, so only the water differs. A second
figure, ``<out>_light.png``: coastal_1C at the camera's depth, 25 m deeper (``optics.depth_offset``)
with the sun only, and 25 m deeper with the vehicle light.
"""
from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import numpy as np
import yaml

from uwrl.sim.optics import available_waters, underwater
from uwrl.sim.underwater import make_underwater

REPO = Path(__file__).resolve().parents[2]
BEFORE_COMMIT = "3f4d11d"     # the old presets were added here and unchanged until the revised model


def _old_water(name: str, commit: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(beta, veiling light) of preset ``name`` at ``commit``, None if it did not exist there."""
    try:
        text = subprocess.run(["git", "show", f"{commit}:conf/water/{name}.yaml"], cwd=REPO, check=True,
                              capture_output=True, text=True).stdout
    except (subprocess.CalledProcessError, FileNotFoundError):
        return None
    d = yaml.safe_load(text)
    return np.asarray(d["beta"], np.float64), np.asarray(d["veiling_light"], np.float64)


def _old_model(rgb: np.ndarray, rng: np.ndarray, beta: np.ndarray, A: np.ndarray) -> np.ndarray:
    """The model before issue 17, on display values: I = J t + A (1 - t), t = exp(-beta r), r = inf -> t = 0."""
    J = rgb.astype(np.float64) / 255.0
    with np.errstate(invalid="ignore"):
        t = np.where(np.isfinite(rng)[..., None], np.exp(-beta * np.where(np.isfinite(rng), rng, 0.0)[..., None]), 0.0)
    return np.clip(np.rint((J * t + A * (1 - t)) * 255), 0, 255).astype(np.uint8)


def render_scene(seed: int = 7):
    """Clean render, range, hit, the camera's depth, ray tilt and unit rays of the panel's view."""
    sim = make_underwater({"camera": {"width": 416, "height": 128}, "scene": {"density": 10.0, "texture": True},
                          "seed": seed})
    try:
        sim.reset(seed=seed, eta=[0.0, 0.0, 2.5, 0.0, -0.05, 0.0])
        p, q = sim.position, sim.quat
        out = sim.camera.render(sim.client, p, q)
        return out, sim.camera.center_depth(p, q), sim.camera.ray_down(q), sim.camera.unit_rays
    finally:
        sim.close()


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "docs" / "water_panel.png"))
    ap.add_argument("--before-commit", default=BEFORE_COMMIT)
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out, z_cam, down, unit_rays = render_scene()
    names = [n for n in available_waters()]
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 1.75 * len(names)), squeeze=False)
    for i, name in enumerate(names):
        old = _old_water(name, args.before_commit)
        new = underwater(out["rgb"], out["range"], name, None, hit=out["hit"], camera_depth=z_cam, ray_down=down)
        panels = [(_old_model(out["rgb"], out["range"], *old) if old else None, "before"),
                  (np.rint(new["image"] * 255).astype(np.uint8), "after")]
        for j, (img, label) in enumerate(panels):
            ax = axes[i, j]
            ax.set_xticks([])
            ax.set_yticks([])
            if img is None:
                ax.text(0.5, 0.5, "(no such preset)", ha="center", va="center", transform=ax.transAxes)
            else:
                ax.imshow(img, interpolation="nearest")
            ax.set_title(f"{name}: {label}", fontsize=9)
    fig.suptitle(f"Same view (camera at {z_cam:.2f} m, 416x128), old model (left) and revised model (right)", fontsize=10)
    fig.tight_layout()
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(path)
    light_path = path.with_name(path.stem + "_light.png")
    deep = {"depth_offset": 25.0}
    views = [("coastal_1C, camera at %.1f m" % z_cam, {}),
             ("coastal_1C, 25 m deeper, sun only", deep),
             ("coastal_1C, 25 m deeper, vehicle light (I0 = 2, 0.2 m above the lens, 60 deg cone)",
              dict(deep, light_intensity=2.0))]
    fig, axes = plt.subplots(len(views), 1, figsize=(5.5, 1.9 * len(views)), squeeze=False)
    for ax, (label, optics) in zip(axes[:, 0], views):
        img = underwater(out["rgb"], out["range"], "coastal_1C", optics, hit=out["hit"], camera_depth=z_cam,
                         ray_down=down, unit_rays=unit_rays)["image"]
        ax.imshow(np.rint(img * 255).astype(np.uint8), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(label, fontsize=8)
    fig.tight_layout()
    fig.savefig(light_path, dpi=100)
    plt.close(fig)
    print(light_path)
    return path


if __name__ == "__main__":
    main()
