"""``trainer=perception``: a perception model (``perception=<name>``) trained on a recorded
dataset (``dataset=<name>``) in the platform's run directory.

What a run does, in order:

1. ``ensure_dataset`` (records the dataset when it is missing), then the model is built with
   fresh weights (seeded) at the dataset's image size: training is the one place untrained
   weights are legitimate; every user of the model loads the checkpoint written in step 4;
2. Adam (``trainer.lr``, default the model's ``perception.lr``) on the train split, batches of
   ``trainer.batch_size`` (default ``perception.batch_size``) in a seeded order per epoch, each
   model fed what its ``compute_loss`` takes (GeoNet: triplets t-1, t, t+1 and K; MonoDepth:
   stereo pairs; the supervised net: frames with depth; WPNet: frames or frame stacks with the
   expert's waypoint label; the transmission CNN: synthetic 16x16
   patches ``I = J t + A (1 - t)`` from the clean renders with the frame's water's veiling light
   and/or the underwater frames with per-pixel transmission); ``train/loss`` every
   ``log_every_steps``, a tqdm bar;
3. every epoch (or ``val_every_steps``): the val split scored (depth: Monodepth2's metrics with
   per-image median scaling for a monocular model, none for stereo / supervised ones; the
   transmission CNN: MAE per water type; a model without an image map: its own
   ``evaluate_batches``) as ``val/...``, and ``checkpoints/last.pt`` (model,
   optimiser, step, RNG): ``resume=<run dir>`` continues from it;
4. at the end: a monocular model's fixed scale factor, the median over training-split images of
   the per-image median ratio gt / pred (DESIGN.md §4; never ground truth at run time), the
   checkpoint ``<run>/model.pt`` (uwrl.perception.checkpoint: what ``perception.checkpoint=``
   takes), the metrics on the test split into ``metrics.json`` (``test/abs_rel`` ... ``test/a3``,
   for a monocular model also ``test/fixed_scale/...``; ``test/transmission_mae[/<water>]``), and
   ``trainer.examples`` test frames recorded to ``run.mcap`` as one episode (``/perception/rgb``,
   ``/perception/depth_gt``, ``/perception/depth_pred`` or the transmission maps), which
   ``make replay RUN=<run> EPISODE=<n>`` shows side by side.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
import torch
from torch import Tensor, nn
from torch.utils.data import DataLoader, default_collate
from tqdm import tqdm

from uwrl.perception.metrics import DEPTH_METRICS, DepthEvaluator, TransmissionEvaluator, fixed_scale
from uwrl.perception.models import MODELS
from uwrl.perception.models.transmission import crop_to_dense
from uwrl.registry import TRAINERS
from uwrl.train.loop import Trainer
from uwrl.train.run import Run, print_table
from uwrl.checks import require
from dataclasses import dataclass


@dataclass
class PerceptionTrainerConfig:
    """``trainer=perception`` (uwrl.train.perception): a perception model on a dataset's train split.

    The budget is ``total_steps`` gradient steps, or ``epochs`` passes over the train split
    (exactly one > 0); images at the dataset's size. Validation (val split) and a checkpoint
    every epoch, or every ``val_every_steps``; at the end the monocular scale factor on the train
    split, ``<run>/model.pt`` and the test metrics (``split``)."""
    total_steps: int = 1000               # gradient steps (0: use epochs)
    epochs: float = 0.0                   # passes over the train split (0: use total_steps)
    batch_size: int = 0                   # 0 = the model's perception.batch_size
    lr: float = 0.0                       # Adam; 0 = the model's perception.lr
    num_workers: int = 0                  # DataLoader worker processes (0: in the training process)
    val_every_steps: int = 0              # 0 = once per epoch (and at the end)
    val_images: int = 0                   # val frames scored each time (0 = all; evenly spaced)
    test_images: int = 0                  # test frames scored at the end (0 = all)
    scale_images: int = 400               # train frames for a monocular model's fixed scale (0 = all)
    eval_batch_size: int = 8
    log_every_steps: int = 10
    bf16: bool = False                    # bfloat16 autocast for the networks (geometry and losses stay float32)
    max_grad_norm: float = 0.0            # > 0 clips the gradient norm
    patches_per_frame: int = 16           # transmission_cnn: synthetic 16x16 patches per frame of a batch
    triplet_gap: int = 1                  # geonet: frames between the target and each source (t-k, t, t+k)
    transmission_targets: str = "both"    # transmission_cnn: patches (the seed's) | frames (per-pixel gt) | both
    examples: int = 8                     # test frames recorded to run.mcap (RGB, gt and predicted maps)
    split: str = "test"                   # where the final metrics come from (val for tuning)

    def __post_init__(self) -> None:
        require(self.total_steps >= 0 and self.epochs >= 0 and (self.total_steps > 0) != (self.epochs > 0),
               f"trainer: set exactly one budget, total_steps or epochs > 0 (got total_steps={self.total_steps}, "
               f"epochs={self.epochs}) (fix: trainer.total_steps=1000 trainer.epochs=0)")
        for k in ("batch_size", "num_workers", "val_every_steps", "val_images", "test_images", "scale_images",
                  "examples"):
            require(getattr(self, k) >= 0, f"trainer.{k} must be >= 0 (got {getattr(self, k)})")
        require(self.lr >= 0 and self.max_grad_norm >= 0, "trainer.lr and trainer.max_grad_norm must be >= 0")
        require(self.eval_batch_size > 0 and self.log_every_steps > 0 and self.patches_per_frame > 0,
               "trainer.eval_batch_size, log_every_steps and patches_per_frame must be > 0")
        require(self.transmission_targets in ("patches", "frames", "both"),
               f"trainer.transmission_targets must be patches, frames or both (got {self.transmission_targets})")
        require(self.split in ("val", "test"), f"trainer.split must be val or test (got {self.split})")

__all__ = ["train_perception", "model_settings", "camera_of", "spaced", "predict_depth",
           "evaluate_depth", "evaluate_transmission", "train_scale_factor", "autocast_networks"]

TOPIC = "/perception"


# ---------------------------------------------------------------------------- building blocks
def model_settings(perception_cfg: Any, name: str, hw: tuple[int, int] | None):
    """The model's settings dataclass from ``cfg.perception`` (less name/checkpoint), at ``hw``
    = (height, width) when the model has an input size."""
    from omegaconf import DictConfig, OmegaConf

    cls = MODELS[name].settings_cls
    d = OmegaConf.to_container(perception_cfg, resolve=True) if isinstance(perception_cfg, DictConfig) else dict(perception_cfg)
    names = {f.name for f in dataclasses.fields(cls)}
    kw = {k: v for k, v in d.items() if k in names}
    if hw is not None and "height" in names:
        kw["height"], kw["width"] = int(hw[0]), int(hw[1])
    return cls(**kw)


def camera_of(ds) -> dict[str, float]:
    """A stereo model's camera: fx / W and the baseline (m) of the dataset's rig."""
    return {"fx_over_width": float(ds.K[0, 0]) / ds.width, "baseline": float(ds.baseline)}


def spaced(n: int, k: int) -> list[int]:
    """``k`` indices evenly spaced over ``range(n)`` (all of them when k is 0 or >= n)."""
    if k <= 0 or k >= n:
        return list(range(n))
    return sorted({int(i) for i in np.linspace(0, n - 1, k).round()})


def _to_float(x):
    if isinstance(x, Tensor):
        return x.float() if x.is_floating_point() else x
    if isinstance(x, (list, tuple)):
        return type(x)(_to_float(v) for v in x)
    if isinstance(x, dict):
        return {k: _to_float(v) for k, v in x.items()}
    return x


def autocast_networks(model: nn.Module) -> nn.Module:
    """bfloat16 autocast inside the model's sub-networks (its direct children; a ModuleList's
    members one by one) while the model is in training mode; their outputs come back as float32,
    so view-synthesis geometry (pixel coordinates, warps) and the losses stay float32. Weights,
    state_dict and evaluation (eval mode) are unchanged."""
    def wrap(child: nn.Module) -> None:
        inner = child.forward

        def forward(*a, **k):
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=model.training):
                out = inner(*a, **k)
            return _to_float(out)

        child.forward = forward

    for child in model.children():
        if isinstance(child, (nn.ModuleList, nn.ModuleDict)):
            for sub in child.children():
                wrap(sub)
        else:
            wrap(child)
    return model


@torch.no_grad()
def predict_depth(model, rgb: Tensor, camera: dict | None = None) -> Tensor:
    """(B, 1, H, W) depth in m of ``model.predict`` (a monocular model's before its scale)."""
    return model.predict(rgb, **(camera or {}))


def _frames(ds, indices: Sequence[int], batch_size: int, desc: str, progress: bool) -> Iterable[dict]:
    for i in tqdm(range(0, len(indices), batch_size), desc=desc, leave=False, disable=not progress, file=sys.stderr,
                  mininterval=1.0 if sys.stderr.isatty() else 30.0):
        yield default_collate([ds[j] for j in indices[i:i + batch_size]])


def evaluate_depth(predict: Callable[[Tensor], Tensor], ds, indices: Sequence[int], scalings: Sequence[Any],
                   min_depth: float, max_depth: float, batch_size: int = 8, progress: bool = False) -> list[DepthEvaluator]:
    """One ``DepthEvaluator`` per scaling ("median", "none" or a fixed factor) over frames ``indices``."""
    evs = [DepthEvaluator(min_depth, max_depth, s) for s in scalings]
    for b in _frames(ds, indices, batch_size, "depth metrics", progress):
        pred = predict(b["rgb"])
        for ev in evs:
            ev.update(b["depth"], pred, groups=b.get("water"))      # per water type too: ev.result(group=...)
    return evs


@torch.no_grad()
def evaluate_transmission(model, ds, indices: Sequence[int], batch_size: int = 8, progress: bool = False) -> dict:
    """MAE of the dense map against the ground truth at each patch's centre, pixels with geometry."""
    ev = TransmissionEvaluator()
    for b in _frames(ds, indices, batch_size, "transmission MAE", progress):
        ev.update(model.dense(b["rgb"])[:, 0], crop_to_dense(b["transmission"])[:, 0], crop_to_dense(b["hit"])[:, 0],
                  list(b["water"]))
    return ev.result()


def train_scale_factor(predict: Callable[[Tensor], Tensor], ds, indices: Sequence[int], min_depth: float,
                       max_depth: float, batch_size: int = 8, progress: bool = False) -> tuple[float, list[float]]:
    """A monocular model's fixed scale: the median over images of each image's median ratio
    ``median(gt) / median(pred)`` (pixels with geometry in the depth range). Returns (scale, ratios)."""
    ev, = evaluate_depth(predict, ds, indices, ["median"], min_depth, max_depth, batch_size, progress)
    return fixed_scale(ev.ratios), ev.ratios


def _map_kind(kind: str) -> bool:
    """Whether a model's output is an image map the trainer scores (depth, transmission); any other
    model scores itself (``evaluate_batches``)."""
    return kind in ("depth", "transmission")


class PredictedDepth(torch.utils.data.Dataset):
    """A frame dataset whose ``depth`` is a trained depth model's prediction from the frame's RGB (at the
    frame's size, in [0, ``max_depth``] m, every pixel valid: ``hit`` all true), as the observation
    path gives a policy; the simulator's depth moves to ``depth_gt`` / ``hit_gt``."""

    def __init__(self, ds, checkpoint: str, max_depth: float):
        from uwrl.perception.builders import load_perception

        self.ds, self.max_depth = ds, float(max_depth)
        self.model = load_perception(None, checkpoint)
        if self.model.output_kind != "depth":
            raise ValueError(f"depth_checkpoint {checkpoint} holds a {self.model.output_kind} model, not depth "
                             f"(fix: a depth model's model.pt, e.g. latest:quad_depth)")

    def __len__(self) -> int:
        return len(self.ds)

    def __getattr__(self, name):
        if name == "ds":
            raise AttributeError(name)
        return getattr(self.ds, name)

    def __getitem__(self, i: int) -> dict:
        import torch.nn.functional as F

        s = dict(self.ds[i])
        pred = self.model(s["rgb"][None])
        if pred.shape[-2:] != s["rgb"].shape[-2:]:
            pred = F.interpolate(pred, size=s["rgb"].shape[-2:], mode="bilinear", align_corners=False)
        s["depth_gt"], s["hit_gt"] = s["depth"], s["hit"]
        s["depth"] = pred[0].clamp(0.0, self.max_depth)
        s["hit"] = torch.ones_like(s["hit"])
        return s


def samples_of(model, ds):
    """The samples ``model`` trains and is scored on from a frame dataset: its own (``sample_dataset``:
    e.g. frame stacks), on another model's predicted depth when its settings say ``depth_source=predicted``."""
    s = model.settings
    if getattr(s, "depth_source", "gt") == "predicted":
        ds = PredictedDepth(ds, s.depth_checkpoint, getattr(s, "max_depth", 20.0))
    return model.sample_dataset(ds)


def dataset_hash_of(root) -> str:
    """A recorded dataset's identity: its manifest's config hash (12 characters)."""
    return str(json.loads((Path(root) / "manifest.json").read_text()).get("config_hash", ""))[:12]


def _depth_row(prefix: str, r: dict) -> dict[str, Any]:
    return {f"{prefix}/{k}": r[k] for k in DEPTH_METRICS}


# ---------------------------------------------------------------------------- the trainer
class PerceptionTrainer(Trainer):
    """Progress in gradient steps over the dataset's train split (seeded order per epoch); the
    validation scores the val split; every validation writes a checkpoint."""

    unit = "step"
    at_end = True

    def __init__(self, cfg, run: Run, resume_state: dict | None):
        super().__init__(cfg, run, resume_state)
        self.step, self.bs = 0, 0

    def setup(self) -> None:
        from uwrl.data.dataset import McapDataset
        from uwrl.data.record import ensure_dataset

        cfg, T, P = self.cfg, self.T, self.cfg.perception
        name = self.name = P.name
        if name not in MODELS:
            raise ValueError(f"trainer=perception trains a perception model, not perception={name} "
                             f"(fix: perception=<one of {', '.join(sorted(MODELS))}>)")
        if P.get("checkpoint"):
            raise ValueError(f"trainer=perception trains perception={name} from scratch; perception.checkpoint is for "
                             f"users of a trained model (fix: drop perception.checkpoint={P.checkpoint})")
        if cfg.get("dataset") is None:
            raise ValueError("trainer=perception needs a dataset (fix: dataset=underwater_small)")
        self.root = root = ensure_dataset(cfg, progress=bool(cfg.logger.progress))
        D = cfg.dataset
        self.min_depth, self.max_depth = float(D.min_depth), float(D.max_depth)
        cls = MODELS[name]
        self.train_ds = McapDataset(root, "train", cls.dataset_mode, gap=T.triplet_gap)
        hw = (self.train_ds.height, self.train_ds.width)
        if min(hw) < cls.min_train_side:
            raise ValueError(f"perception={name} needs images of at least {cls.min_train_side} px each way; "
                             f"{D.name} is {hw[1]}x{hw[0]} (fix: a dataset with a larger camera, "
                             f"e.g. dataset.sim.camera.height=64 and a new dataset.name)")
        settings = model_settings(P, name, hw)
        if getattr(settings, "depth_source", "gt") == "predicted":     # the run's settings name the depth model's file
            from uwrl.perception.checkpoint import load_checkpoint

            settings.depth_checkpoint = load_checkpoint(settings.depth_checkpoint)["path"]
        if "height" in P and (int(P.height), int(P.width)) != hw:
            print(f"uwrl: trainer=perception trains at the dataset's {hw[1]}x{hw[0]} "
                  f"(perception.height/width {P.width}x{P.height} apply to a checkpoint's users only)", file=sys.stderr)
        self.model = model = cls(settings)
        self.train_ds = samples_of(model, self.train_ds)
        if T.bf16:
            autocast_networks(model)
        self.bs = bs = int(T.batch_size or settings.batch_size)
        self.lr = lr = float(T.lr or settings.lr)
        self.opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=float(getattr(settings, "weight_decay", 0.0)))
        self.spe = len(self.train_ds) // bs
        if self.spe == 0:
            raise ValueError(f"trainer.batch_size={bs} exceeds the {len(self.train_ds)} training samples of {D.name} "
                             f"(fix: a smaller trainer.batch_size)")
        self._total = int(T.total_steps) if T.total_steps > 0 else int(math.ceil(T.epochs * self.spe))
        self.camera = camera_of(self.train_ds) if cls.camera_keys else {}
        self.monocular, self.kind = bool(cls.monocular), cls.output_kind
        self.validation_key = {"depth": "val/abs_rel", "transmission": "val/transmission_mae"}.get(
            self.kind, f"val/{getattr(cls, 'validation_metric', 'loss')}")
        self.val_ds = samples_of(model, McapDataset(root, "val", "frame"))
        self.dataset_hash = dataset_hash_of(root)
        self.describe = {"dataset": D.name, "image": f"{hw[1]}x{hw[0]}", "model": name, "steps": self._total,
                         "batch_size": bs, "lr": lr, "epochs": round(self._total * bs / len(self.train_ds), 2),
                         "bf16": bool(T.bf16),
                         **({"depth_range_m": f"({self.min_depth:g}, {self.max_depth:g})"} if self.kind == "depth" else {})}
        self.describe.update(model.training_settings(T))
        if self.resume_state is not None:
            model.load_state_dict(self.resume_state["model"])
            self.opt.load_state_dict(self.resume_state["optimizer"])
            self.step = int(self.resume_state["step"])
            self.run.restore(self.resume_state)
        self.logs: list[dict] = []
        model.train()

    @property
    def progress(self) -> int:
        return self.step

    @property
    def total(self) -> int:
        return self._total

    @property
    def frames_seen(self) -> int:
        return self.step * self.bs

    def cadence(self) -> tuple[int, int, int]:
        val_every = int(self.T.val_every_steps or self.spe)
        return int(self.T.log_every_steps), val_every, val_every

    def collect(self):
        """Minibatches of the train split; an epoch's order from the seed and the epoch number,
        so a resumed run continues the same sequence."""
        T, bs, spe, n = self.T, self.bs, self.spe, len(self.train_ds)
        while self.step < self._total:
            epoch, offset = divmod(self.step, spe)
            order = torch.randperm(n, generator=torch.Generator().manual_seed(self.cfg.seed * 100_003 + epoch))
            batches = [order[k * bs:(k + 1) * bs].tolist() for k in range(offset, min(spe, offset + self._total - self.step))]
            yield from DataLoader(self.train_ds, batch_sampler=batches, num_workers=T.num_workers, collate_fn=default_collate)

    def learn(self, b) -> None:
        T, model = self.T, self.model
        kw = model.loss_inputs(b, seed=self.cfg.seed * 1_000_003 + self.step, trainer=T)
        loss, parts = model.training_loss(**kw)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"non-finite training loss ({float(loss)}) at step {self.step} of perception="
                                     f"{self.name} (fix: a lower trainer.lr, or trainer.max_grad_norm=1)")
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if T.max_grad_norm > 0:
            nn.utils.clip_grad_norm_(model.parameters(), T.max_grad_norm)
        self.opt.step()
        self.step += 1
        self.logs.append(parts)

    def log_row(self, seconds: float, advanced: int) -> dict:
        logs = self.logs
        row = {"train/loss": float(np.mean([p["loss"] for p in logs])),
               **{f"train/{k}": float(np.mean([p[k] for p in logs])) for k in logs[0] if k != "loss"},
               "train/step": float(self.step), "train/epoch": self.step / self.spe, "train/lr": self.lr,
               "train/samples_per_s": advanced * self.bs / max(seconds, 1e-9)}
        logs.clear()
        return row

    def postfix(self, row: dict) -> dict:
        return ({"loss": f"{row['train/loss']:.4f}"} if row else {}) | {"val": f"{self.last_eval:.4f}"}

    def validate(self) -> dict[str, float]:
        T, model = self.T, self.model
        model.eval()
        idx = spaced(len(self.val_ds), T.val_images)
        if self.kind == "depth":
            ev, = evaluate_depth(lambda rgb: predict_depth(model, rgb, self.camera), self.val_ds, idx,
                                 ["median" if self.monocular else "none"], self.min_depth, self.max_depth, T.eval_batch_size)
            row = _depth_row("val", ev.result())
        elif not _map_kind(self.kind):
            row = {f"val/{k}": v for k, v in model.evaluate_batches(_frames(self.val_ds, idx, T.eval_batch_size, "", False)).items()}
        else:
            r = evaluate_transmission(model, self.val_ds, idx, T.eval_batch_size)
            row = {"val/transmission_mae": r["mae"], **{f"val/transmission_mae/{w}": v for w, v in r["per_water"].items()}}
        model.train()
        return row

    def periodic_checkpoint(self) -> None:
        self.run.save({"model": self.model.state_dict(), "optimizer": self.opt.state_dict(), "step": self.step,
                       "frames": self.step * self.bs})

    def finish(self) -> dict:
        from uwrl.perception.checkpoint import save_checkpoint

        self.periodic_checkpoint()
        return _finish(self.cfg, self.run, self.model, self.name, self.root, self.dataset_hash, self.camera, self.step,
                       self.bs, self.describe, save_checkpoint)


@TRAINERS.register("perception", schema=PerceptionTrainerConfig)
def train_perception(cfg, run: Run, resume_state: dict | None = None) -> dict:
    return PerceptionTrainer(cfg, run, resume_state)()


def score_split(cfg, model, name: str, root, dataset_hash: str, camera: dict, scale: float | None = None) -> dict:
    """The final metrics of ``model`` on ``trainer.split`` of the dataset at ``root``: depth metrics
    (a monocular model's with per-image median scaling and with its fixed training-split ``scale``,
    computed here when None), each also per water type (``<split>/water/<w>/...``), or the
    transmission MAE overall and per water type."""
    from uwrl.data.dataset import McapDataset

    T, D = cfg.trainer, cfg.dataset
    progress = bool(cfg.logger.progress)
    min_depth, max_depth = float(D.min_depth), float(D.max_depth)
    cls = MODELS[name]
    model.eval()
    split = T.split
    test_ds = samples_of(model, McapDataset(root, split, "frame"))
    idx = spaced(len(test_ds), T.test_images)
    final: dict[str, Any] = {}
    if not _map_kind(cls.output_kind):             # a model that scores itself (WPNet: waypoint errors)
        r = model.evaluate_batches(_frames(test_ds, idx, T.eval_batch_size, f"{split} metrics", progress))
        final.update({f"{split}/{k}": v for k, v in r.items()})
        final[f"{split}/images"] = len(idx)
        final[f"{split}/frames_total"] = len(test_ds)
        final[f"{split}/dataset_hash"] = dataset_hash
        return final

    def predict(rgb: Tensor) -> Tensor:
        return predict_depth(model, rgb, camera)

    if cls.monocular:
        if scale is None:
            frames_ds = McapDataset(root, "train", "frame")
            scale, ratios = train_scale_factor(predict, frames_ds, spaced(len(frames_ds), T.scale_images), min_depth,
                                               max_depth, T.eval_batch_size, progress)
            final[f"{split}/scale_factor_images"] = len(ratios)
        final[f"{split}/scale_factor"] = scale
    if cls.output_kind == "depth":
        scalings = ["median", scale] if cls.monocular else ["none"]
        evs = evaluate_depth(predict, test_ds, idx, scalings, min_depth, max_depth, T.eval_batch_size, progress)
        r = evs[0].result()
        final.update(_depth_row(split, r))
        final[f"{split}/scaling"] = r["scaling"]
        if cls.monocular:
            final[f"{split}/median_ratio_std"] = r["ratio_std_over_median"]
            final.update(_depth_row(f"{split}/fixed_scale", evs[1].result()))
        for w in evs[0].groups:     # the water decides how far anything can be seen: one row per water type
            rw = evs[0].result(group=w)
            final.update(_depth_row(f"{split}/water/{w}", rw))
            final[f"{split}/water/{w}/images"] = rw["images"]
            if cls.monocular:
                final.update(_depth_row(f"{split}/fixed_scale/water/{w}", evs[1].result(group=w)))
        final[f"{split}/images"] = r["images"]
        final[f"{split}/depth_range_m"] = r["depth_range_m"]
    else:
        r = evaluate_transmission(model, test_ds, idx, T.eval_batch_size, progress)
        final[f"{split}/transmission_mae"] = r["mae"]
        final.update({f"{split}/transmission_mae/{w}": v for w, v in r["per_water"].items()})
        final[f"{split}/images"] = len(idx)
    final[f"{split}/frames_total"] = len(test_ds)
    final[f"{split}/dataset_hash"] = dataset_hash          # the split's identity (the dataset's config hash)
    return final


def _finish(cfg, run: Run, model, name: str, root, dataset_hash: str, camera: dict, step: int, bs: int, describe: dict,
            save_checkpoint) -> dict:
    """Scale factor, model.pt, test metrics, example frames, metrics.json and the table."""
    from uwrl.data.dataset import McapDataset

    T, D = cfg.trainer, cfg.dataset
    split = T.split
    final = score_split(cfg, model, name, root, dataset_hash, camera)
    scale = final.get(f"{split}/scale_factor")
    extra = {"exp_name": cfg.exp_name, "seed": int(cfg.seed), "run_dir": str(run.dir), "dataset": str(D.name),
             "dataset_hash": dataset_hash, "steps": int(step), "batch_size": int(bs),
             "samples": int(step * bs), "metrics": {k: v for k, v in final.items() if isinstance(v, (int, float))}}
    seen = McapDataset(root, "train", "frame")          # the camera the model was trained on
    source = {"experiment": str(cfg.exp_name), "simulator": str(D.simulator),
              "camera": {"width": int(seen.width), "height": int(seen.height), "K": np.asarray(seen.K, float).tolist()}}
    path = save_checkpoint(run.dir / "model.pt", model, scale_factor=scale, camera=camera or None, source=source, extra=extra)
    final["model"] = str(path)
    _record_examples(run, model, samples_of(model, McapDataset(root, split, "frame")), camera, scale, T.examples, step * bs,
                     float(D.min_depth), float(D.max_depth))
    run.log(step * bs, {k: v for k, v in final.items() if isinstance(v, float)}, curve=False)
    run.finish(final, describe)
    print_table(f"{cfg.exp_name}: perception={name} on the {split} split of {D.name} ({final[f'{split}/images']} frames, "
                f"{step} steps x {bs}, {run.wall / 60:.1f} min)", final, describe)
    print(f"model checkpoint: {path} (perception={name} perception.checkpoint={path})")
    print(f"run directory: {run.dir}")
    return final


@torch.no_grad()
def _record_examples(run: Run, model, ds, camera: dict, scale: float | None, n: int, frames: int,
                     min_depth: float, max_depth: float) -> None:
    """``n`` evenly spaced frames of ``ds`` with the model's map beside the ground truth, one episode."""
    from uwrl.perception.metrics import depth_errors

    if n <= 0:
        return
    images, values = [], []
    for i in spaced(len(ds), n):
        s = ds[i]
        rgb = s["rgb"][None]
        hit = s["hit"][0].numpy()
        im = {f"{TOPIC}/rgb": (s["rgb"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)}
        if not _map_kind(model.output_kind):       # the image and its depth, the model's errors as values
            im[f"{TOPIC}/depth_gt"] = np.where(hit, s["depth"][0].numpy(), 0).astype(np.float32)
            values.append(model.evaluate_batches([default_collate([s])]))
        elif model.output_kind == "depth":
            pred = (model.predict(rgb, **camera) * (scale or 1.0))[0, 0].numpy().astype(np.float32)
            gt = np.where(hit, s["depth"][0].numpy(), 0).astype(np.float32)
            im[f"{TOPIC}/depth_gt"], im[f"{TOPIC}/depth_pred"] = gt, pred
            e = depth_errors(s["depth"][0], pred, min_depth, max_depth, "none")
            values.append({"abs_rel": e["abs_rel"], "rmse": e["rmse"]} if e else {})
        else:
            pred = model.predict(rgb)[0, 0].numpy()
            gt = s["transmission"][0].numpy()
            im[f"{TOPIC}/transmission_gt"] = (np.where(hit, gt, 0) * 255).round().astype(np.uint8)
            im[f"{TOPIC}/transmission_pred"] = (np.clip(pred, 0, 1) * 255).round().astype(np.uint8)
            values.append({"transmission_mae": float(np.abs(pred - gt)[hit].mean()) if hit.any() else 0.0})
        images.append(im)
    run.record_frames("eval", frames, images, values, {"examples": "perception", "split": str(ds.split)})


def evaluate_perception_run(cfg, run_dir: Path) -> tuple[dict, dict]:
    """``make eval RUN=<perception run>``: score the run's ``model.pt`` (its fixed scale as saved) on
    ``trainer.split`` again, e.g. after uwrl gained a metric; returns (metrics, settings)."""
    from uwrl.data.record import ensure_dataset
    from uwrl.perception.checkpoint import load_checkpoint, model_from_checkpoint

    name = cfg.perception.name
    ck = load_checkpoint(run_dir / "model.pt", name)
    model = model_from_checkpoint(ck)
    root = ensure_dataset(cfg, progress=bool(cfg.logger.progress))
    dataset_hash = dataset_hash_of(root)
    trained_on = (ck.get("extra") or {}).get("dataset_hash", dataset_hash)
    if dataset_hash != trained_on:
        raise ValueError(f"{run_dir}: data/{cfg.dataset.name} was recorded with another config ({dataset_hash}) than the "
                         f"run's ({trained_on}) (fix: make dataset DATASET={cfg.dataset.name} ARGS=overwrite=true with the run's config)")
    final = score_split(cfg, model, name, root, dataset_hash, ck.get("camera") or {}, ck.get("scale_factor"))
    final["model"] = str(run_dir / "model.pt")
    settings = {"dataset": cfg.dataset.name, "model": name, "split": cfg.trainer.split}
    return final, settings
