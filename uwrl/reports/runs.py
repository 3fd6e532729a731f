"""Run lookups and cell formats the closed-loop tables share (``make obstacle-table``, ``make arm-table``,
``make quad-table``): which finished run of an experiment is its row, and how frames and wall time read."""
from __future__ import annotations

import json
from pathlib import Path


def latest_run(outputs: Path, exp: str, subs: str | tuple[str, ...] = "", split: str | None = None) -> Path | None:
    """The newest run of ``exp`` that holds one of the evaluations ``subs`` ("": its own final one),
    finished and not marked failed, among those scored on the most test episodes (a quick run on
    the first few test scenes must not displace the full test as the row). ``split``: only runs
    whose evaluation says it scored that split (a tuning run on validation scenes is no row)."""
    from uwrl.train.status import is_failed, is_finished

    subs = (subs,) if isinstance(subs, str) else subs
    done = [p for p in (Path(outputs) / exp).glob("*") if not is_failed(p) and any(is_finished(p / d) for d in subs)]
    if split is not None:
        done = [p for p in done if _metrics(p, subs).get("eval/split", split) == split]
    return max(done, key=lambda p: (_episodes(p, subs), p.name), default=None)


def _metrics(run: Path, subs: tuple[str, ...]) -> dict:
    """metrics.json of the first of ``subs`` that ``run`` holds ({} when none)."""
    path = next((run / d / "metrics.json" for d in subs if (run / d / "metrics.json").is_file()), None)
    return json.loads(path.read_text()) if path else {}


def _episodes(run: Path, subs: tuple[str, ...]) -> int:
    """Test episodes of the first of ``subs`` that ``run`` holds (0 when its metrics do not say)."""
    return int(_metrics(run, subs).get("eval/episodes") or 0)


def wall_text(s: float) -> str:
    return f"{s:.0f} s" if s < 60 else f"{s / 60:.1f} min"


def frames_text(n: int) -> str:
    return "–" if not n else (f"{n / 1000:.0f} k" if n >= 10_000 else str(n))
