"""Record a perception dataset (``make dataset DATASET=<name>``) and make sure one exists
(:func:`ensure_dataset`, what an experiment calls before it trains).

Per scene (one MCAP each, :mod:`uwrl.data.format`): the backend's part (its ``DATASETS`` entry,
:func:`scene_recorder`) builds scene ``seed`` of its split and records ``sequences_per_scene``
sequences of ``frames_per_sequence`` frames at ``rate_hz``, each from a seeded start after
``warmup_s`` of its policy: :mod:`uwrl.data.underwater` (a stereo rig in several waters under a
wandering policy) and :mod:`uwrl.data.quadrotor` (the map expert flown with setpoint noise, its
labels in every frame). A collision ends its sequence early (counted in the manifest).

Everything random is seeded by (``seed``, scene seed, sequence): the same settings give the same
files byte for byte on the same machine (the manifest's ``content_hash`` = sha256 over the files'
sha256). A recording goes into ``.<name>.partial/`` and is renamed when complete, so a killed run
never leaves a dataset that looks finished. A recorded dataset is checked before use
(:mod:`uwrl.data.integrity`) and a damaged or missing scene file is recorded again with its seeds
(:func:`refresh_dataset`): the same file, byte for byte, on the same machine.
"""
from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
import os
import platform
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable


from uwrl.registry import DATASETS
from uwrl.versions import package_versions

from . import format as F
from .format import DATA_DIR, DatasetError, dataset_dir, repair_command
from .index import sha256_of
from .settings import SPLIT_NAMES, DatasetSettings, settings_from

__all__ = ["DATA_DIR", "DatasetError", "scene_recorder", "record_dataset", "ensure_dataset",
           "refresh_dataset", "repair_command", "dataset_dir", "check_manifest", "config_hash"]


def config_hash(settings: DatasetSettings) -> str:
    blob = json.dumps(settings.content_config(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def scene_recorder(settings: DatasetSettings) -> Callable:
    """The backend's part of the recorder (``DATASETS`` entry of ``settings.simulator``): it
    records one scene's sequences into an MCAP and returns the scene's summary."""
    if settings.simulator not in DATASETS.names():
        raise DatasetError(f"no dataset recorder for simulator={settings.simulator!r}; backends that record datasets: "
                           f"{', '.join(DATASETS.names())} (fix: dataset.simulator=<one of them>, or register the "
                           f"backend's scene recorder with @DATASETS.register)")
    return DATASETS.get(settings.simulator)


def _record_job(job) -> dict[str, Any]:
    """One scene in a spawned worker (which imports the backend's module itself)."""
    import importlib

    module, settings, split, index, seed, path = job
    importlib.import_module(module)
    s = settings_from(settings)
    return scene_recorder(s)(s, split, index, seed, path)


# ------------------------------------------------------------------------------ a dataset
def record_dataset(settings: Any, out_dir: str | Path, workers: int = 1, progress: bool = True) -> dict[str, Any]:
    """Record every scene of every split into ``out_dir`` (replaced if it exists); returns the manifest."""
    from tqdm import tqdm

    settings = settings_from(settings)
    record = scene_recorder(settings)
    if int(workers) < 1:
        raise DatasetError(f"dataset: workers must be >= 1 (got {workers}) (fix: workers=1)")
    out_dir = Path(out_dir)
    tmp = out_dir.parent / f".{out_dir.name}.partial"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    jobs = []
    for split in SPLIT_NAMES:
        for i, seed in enumerate(settings.scene_seeds(split)):
            jobs.append((split, i, seed, tmp / split / f"scene_{seed:07d}.mcap"))
    planned = sum(settings.planned_frames().values())
    t0 = time.perf_counter()
    summaries = []
    bar = tqdm(total=planned, unit="fr", desc=f"dataset {settings.name}", dynamic_ncols=True, disable=not progress,
               file=sys.stderr)
    try:
        if workers == 1 or len(jobs) == 1:
            for split, i, seed, path in jobs:
                summaries.append(record(settings, split, i, seed, path, on_frame=lambda: bar.update(1)))
                short = settings.sequences_per_scene * settings.frames_per_sequence - summaries[-1]["frames"]
                if short:
                    bar.total -= short
                    bar.refresh()
        else:
            import multiprocessing as mp

            d = settings.to_dict()
            with mp.get_context("spawn").Pool(min(int(workers), len(jobs))) as pool:
                for summary in pool.imap_unordered(_record_job, [(record.__module__, d, *j) for j in jobs]):
                    summaries.append(summary)
                    bar.update(summary["frames"])
                    short = settings.sequences_per_scene * settings.frames_per_sequence - summary["frames"]
                    if short:
                        bar.total -= short
                        bar.refresh()
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    order = {s: i for i, s in enumerate(SPLIT_NAMES)}
    summaries.sort(key=lambda s: (order[s["split"]], s["scene_index"]))
    manifest = _manifest(settings, tmp, summaries, seconds, workers)
    (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    if out_dir.exists():
        shutil.rmtree(out_dir)
    tmp.rename(out_dir)
    return manifest


def _file_row(root: Path, summary: dict) -> dict:
    """A manifest ``files`` row: what :mod:`uwrl.data.integrity` checks a scene file against."""
    p = Path(summary["path"])
    row = {"path": p.relative_to(root).as_posix(), "split": summary["split"], "scene_seed": summary["scene_seed"],
           "sequences": summary["sequences"], "frames": summary["frames"], "collisions": summary["collisions"]}
    if "water_frames" in summary:            # a backend that records in several waters
        row["water_frames"] = summary["water_frames"]
    return {**row, "bytes": p.stat().st_size, "sha256": sha256_of(p)}


def _totals(files: list[dict]) -> dict:
    """The manifest's sums over its files: counts and frames per water per split, bytes, content hash."""
    counts = {split: {"scenes": 0, "sequences": 0, "frames": 0, "collisions": 0} for split in SPLIT_NAMES}
    water_frames: dict[str, dict[str, int]] = {}
    for f in files:
        c = counts[f["split"]]
        c["scenes"] += 1
        for k in ("sequences", "frames", "collisions"):
            c[k] += f[k]
        if "water_frames" in f:
            w = water_frames.setdefault(f["split"], {})
            for name, n in f["water_frames"].items():
                w[name] = w.get(name, 0) + n
    content = hashlib.sha256("".join(f"{f['path']} {f['sha256']}\n" for f in files).encode()).hexdigest()
    return {"counts": counts, "frames_total": sum(c["frames"] for c in counts.values()), "water_frames": water_frames,
            "content_hash": content, "bytes_total": sum(f["bytes"] for f in files)}


def _manifest(settings: DatasetSettings, root: Path, summaries: list[dict], seconds: float, workers: int) -> dict:
    from uwrl.sim.camera import Camera

    files = [_file_row(root, s) for s in summaries]
    totals = _totals(files)
    cam_cfg = settings.camera_config()
    cam = Camera(cam_cfg)
    return {
        "format": F.FORMAT, "version": F.VERSION, "name": settings.name,
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "config": settings.to_dict(), "content_config": settings.content_config(), "config_hash": config_hash(settings),
        "counts": totals["counts"], "frames_total": totals["frames_total"], "water_frames": totals["water_frames"],
        "splits": {s: settings.scene_seeds(s) for s in SPLIT_NAMES},
        "camera": {"width": cam.width, "height": cam.height, "K": cam.K.tolist(), "hfov_deg": cam_cfg.hfov_deg,
                   "near": cam.near, "far": cam.far, **settings.rig()},
        "eval_depth_range_m": [settings.min_depth, settings.max_depth],
        "policy": settings.policy_summary,
        "files": files, "content_hash": totals["content_hash"], "bytes_total": totals["bytes_total"],
        "record_seconds": round(seconds, 2), "workers": int(workers), "versions": package_versions(),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
    }


# -------------------------------------------------------------------------- ensure / check
def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def _fix(name: str) -> str:
    return (f"fix: give the changed dataset a new name (dataset.name=<new>), or re-record it: "
            f"make dataset DATASET={name} ARGS=\"overwrite=true\"")


def check_manifest(settings: DatasetSettings, d: Path) -> dict[str, Any]:
    """The manifest of ``d`` when it was made with ``settings``; else a one-line error. (Whether its
    files are as recorded is :func:`uwrl.data.integrity.check_files`' question.)"""
    path = d / "manifest.json"
    try:
        man = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise DatasetError(f"{path}: unreadable manifest ({type(e).__name__}) ({_fix(settings.name)})") from None
    if not isinstance(man, dict) or man.get("format") != F.FORMAT:
        raise DatasetError(f"{path}: not a uwrl dataset manifest ({_fix(settings.name)})")
    if man.get("config_hash") != config_hash(settings):
        old, new = _flat(man.get("content_config", {})), _flat(settings.content_config())
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        shown = ", ".join(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in diff[:3]) + (" ..." if len(diff) > 3 else "")
        raise DatasetError(f"{d} was recorded with a different dataset config ({shown or 'format changed'}) "
                           f"({_fix(settings.name)})")
    return man


@contextlib.contextmanager
def _locked(d: Path):
    """One process at a time records or repairs ``d`` (sweep jobs: one does it, the others wait)."""
    import fcntl

    d.parent.mkdir(parents=True, exist_ok=True)
    with open(d.parent / f".{d.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def refresh_dataset(settings: DatasetSettings, d: Path, full: bool = False, progress: bool = True):
    """Check the scene files of the recorded dataset ``d`` (:mod:`uwrl.data.integrity`; ``full``
    hashes every byte again) and re-record the damaged or missing ones with their seeds; returns
    (manifest, the Damage of each scene re-recorded)."""
    from .integrity import check_files

    settings = settings_from(settings)
    man = check_manifest(settings, d)
    if not check_files(d, full=full):
        return man, []
    with _locked(d):
        return _repair_locked(settings, d, full, progress)


def _repair_locked(settings: DatasetSettings, d: Path, full: bool, progress: bool):
    """:func:`refresh_dataset` with the dataset's lock held (another process may have repaired it meanwhile)."""
    from .integrity import check_files

    man = check_manifest(settings, d)
    damaged = check_files(d, full=full)
    if damaged:
        man = _rerecord(settings, d, man, damaged, progress)
    return man, damaged


def _rerecord(settings: DatasetSettings, d: Path, man: dict, damaged: list, progress: bool) -> dict:
    from tqdm import tqdm

    from .index import build_index

    rows = {r["path"]: r for r in man["files"]}
    t0, same = time.perf_counter(), []
    for dmg in damaged:
        row = rows[dmg.rel]
        print(f"dataset {settings.name}: {dmg.rel}: {dmg.reason}; re-recording it", file=sys.stderr, flush=True)
        seed = int(row["scene_seed"])
        tmp = dmg.path.with_name(f".{dmg.path.name}.partial")
        bar = tqdm(total=int(row["frames"]), unit="fr", desc=dmg.rel, dynamic_ncols=True, disable=not progress,
                   file=sys.stderr)
        try:
            summary = scene_recorder(settings)(settings, row["split"], settings.scene_seeds(row["split"]).index(seed), seed, tmp,
                                   on_frame=lambda: bar.update(1))
            os.replace(tmp, dmg.path)
        except OSError as e:
            raise DatasetError(f"{dmg.path}: damaged ({dmg.reason}) and cannot be re-recorded here ({e.strerror or e}) "
                               f"(fix: make {d} writable, or copy the dataset to a writable root and run "
                               f"make dataset DATASET={settings.name} ARGS=\"root=<that root>\")") from None
        finally:
            bar.close()
            tmp.unlink(missing_ok=True)
        new = _file_row(d, {**summary, "path": dmg.path})
        same.append(new["sha256"] == row["sha256"])
        row.update(new)
        man.setdefault("repairs", []).append({
            "path": dmg.rel, "reason": dmg.reason, "identical": same[-1],
            "utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")})
    totals = _totals(man["files"])
    if not all("water_frames" in r for r in man["files"]):      # a manifest from before per-file water counts
        totals.pop("water_frames")
    man.update(totals)
    tmp = d / f".manifest.json.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(man, indent=1) + "\n")
    os.replace(tmp, d / "manifest.json")
    build_index(d)
    names = ", ".join(x.rel for x in damaged)
    how = ("byte-identical to the first recording" if all(same) else
           f"{len(same) - sum(same)} differ from the first recording (other package versions or machine?); "
           f"the manifest now lists the new ones")
    print(f"dataset {settings.name}: re-recorded {len(damaged)} damaged scene(s) ({names}) in "
          f"{time.perf_counter() - t0:.0f} s; {how}", file=sys.stderr, flush=True)
    return man


def ensure_dataset(cfg: Any, root: str | Path | None = None, workers: int = 1, progress: bool = True,
                   overwrite: bool = False) -> Path:
    """The directory of the config's dataset, recorded first when missing (or ``overwrite``), its
    damaged or missing scene files recorded again (the cheap check of :mod:`uwrl.data.integrity`).

    ``cfg``: the root config (its ``dataset`` node), a dataset node / mapping, or DatasetSettings.
    A dataset on disk made with other settings is a one-line :class:`DatasetError` (a new name or
    ``overwrite=true`` is the fix), never silently used.
    """
    settings = settings_from(cfg)
    d = dataset_dir(settings.name, root)
    if not overwrite and (d / "manifest.json").is_file():
        refresh_dataset(settings, d, progress=progress)
        return d
    with _locked(d):
        if (d / "manifest.json").is_file() and not overwrite:
            _repair_locked(settings, d, False, progress)
            return d
        if not overwrite and d.exists() and any(d.iterdir()):
            raise DatasetError(f"{d} exists but has no manifest.json (not a finished uwrl dataset) "
                               f"(fix: move it away, or re-record: make dataset DATASET={settings.name} ARGS=\"overwrite=true\")")
        return _record_and_index(settings, d, workers, progress)


def _record_and_index(settings: DatasetSettings, d: Path, workers: int, progress: bool) -> Path:
    planned = settings.planned_frames()
    print(f"dataset {settings.name}: recording {sum(planned.values())} frames "
          f"({', '.join(f'{k} {v}' for k, v in planned.items())}) into {d}", file=sys.stderr, flush=True)
    man = record_dataset(settings, d, workers=workers, progress=progress)
    from .index import build_index

    build_index(d)          # the reader's random-access index, once, now
    print(f"dataset {settings.name}: {man['frames_total']} frames, {man['bytes_total'] / 1e6:.1f} MB in "
          f"{man['record_seconds']:.0f} s", file=sys.stderr, flush=True)
    return d
