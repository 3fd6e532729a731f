"""A run directory's outcome, ``status.json``: ``ok`` when the run finished, ``failed`` (with the
error) when it stopped on an error after writing something worth keeping. A run that fails in
set-up, before any result, leaves no directory at all. Every "newest finished run" lookup asks
:func:`is_finished`, so tables and ``latest`` never meet a failed or unfinished run.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

from uwrl.jsonio import dump_json

__all__ = ["STATUS_FILE", "write_status", "read_status", "is_failed", "is_finished", "has_results", "settle_failed_run"]

STATUS_FILE = "status.json"
# what set-up writes before any result: Hydra's record of the job, the resolved config, the
# recording's header and the empty checkpoint folder
CLAIM_FILE = ".uwrl-run"          # made by the run that owns the directory (uwrl.train.runner.claim_run_dir)
_SETUP_FILES = {".hydra", "train.log", "config.yaml", STATUS_FILE, "run.mcap", "checkpoints", CLAIM_FILE}


def write_status(run_dir: Path, status: str, error: str | None = None) -> None:
    body = {"status": status, **({"error": error} if error else {})}
    dump_json(Path(run_dir) / STATUS_FILE, body)


def read_status(run_dir: Path) -> dict | None:
    """The run's status.json, None when it has none (unfinished, or made before status files)."""
    try:
        return json.loads((Path(run_dir) / STATUS_FILE).read_text())
    except (OSError, ValueError):
        return None


def is_failed(run_dir: Path) -> bool:
    return (read_status(run_dir) or {}).get("status") == "failed"


def is_finished(run_dir: Path) -> bool:
    """A run (or an evaluation folder) with its final metrics.json and no failed status."""
    return (Path(run_dir) / "metrics.json").is_file() and not is_failed(run_dir)


def _mcap_messages(path: Path) -> int | None:
    """Messages in a closed MCAP file (its summary), None when it cannot be told."""
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        return None if summary is None or summary.statistics is None else int(summary.statistics.message_count)
    except Exception:  # noqa: BLE001  (any damage means: keep it)
        return None


def has_results(run_dir: Path) -> bool:
    """Anything beyond what set-up writes: a checkpoint, curves, metrics, a model, a recorded
    message, or any file uwrl does not know (kept, to be safe)."""
    run_dir = Path(run_dir)
    if any(p.name not in _SETUP_FILES for p in run_dir.iterdir()):
        return True
    ckpt = run_dir / "checkpoints"
    if ckpt.is_dir() and any(ckpt.iterdir()):
        return True
    mcap = run_dir / "run.mcap"
    return mcap.exists() and _mcap_messages(mcap) != 0


def settle_failed_run(run_dir: Path, error: str, keep_record: bool = False) -> str | None:
    """After a run stopped on an error: remove ``run_dir`` when it holds no result, else mark it
    failed. ``keep_record`` (a sweep job: the summary lists it) keeps a directory without results
    too, with only Hydra's record and the failed status. Returns "removed", "marked" or None (no
    directory)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return None
    if has_results(run_dir):
        write_status(run_dir, "failed", error)
        return "marked"
    if not keep_record:
        shutil.rmtree(run_dir, ignore_errors=True)
        return "removed"
    for name in ("run.mcap", "checkpoints", "config.yaml"):
        p = run_dir / name
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
    write_status(run_dir, "failed", error)
    return "marked"
