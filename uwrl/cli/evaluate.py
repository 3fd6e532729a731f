"""``make eval RUN=<run dir>``: evaluation without exploration (greedy / mean action) of the
run's last checkpoint on the test seeds and the experiment's scenarios, into
``<run dir>/eval/`` (metrics.json, table.md, and run.mcap for ``make replay``).

``ARGS="--perception geonet"`` evaluates the same policy with that perception model in its
observation path instead of the run's own (e.g. a CtrlNet trained on the simulator's depth, run
on GeoNet's), into ``<run dir>/eval_<name>/``; ``--checkpoint`` picks the model (default
``latest``: the newest finished training run of it). ``--set KEY=VALUE`` (repeatable) changes the
run's config for this evaluation only, e.g. ``--set sim.scene.texture=true`` (textured scenes, the
geometry unchanged) or ``--set sim.water=turbid_harbour``; the folder's name then records the change."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uwrl.cli.common import USER_ERRORS, fail
from uwrl.train.evaluate_run import evaluate_run


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="make eval", description=__doc__)
    p.add_argument("run_dir", type=Path)
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--split", default="test", choices=["val", "test"])
    p.add_argument("--perception", default=None, help="run the policy on this perception model's maps instead")
    p.add_argument("--checkpoint", default="latest", help="its checkpoint (default: latest)")
    p.add_argument("--threads", type=int, default=0, help="torch threads (default 0: the idle cores, see uwrl.threads)")
    p.add_argument("--set", dest="changes", action="append", default=[], metavar="KEY=VALUE",
                   help="change the run's config for this evaluation (repeatable), e.g. sim.scene.texture=true")
    a = p.parse_args(argv)
    if not a.run_dir.is_dir():
        print(f"make eval: {a.run_dir} is not a directory (fix: RUN=outputs/<exp>/<timestamp>)", file=sys.stderr)
        return 2
    try:
        if a.threads < 0:
            raise ValueError(f"--threads must be >= 0 (got {a.threads}) (fix: --threads 1, or 0 for the idle cores)")
        evaluate_run(a.run_dir, a.episodes, a.split, a.perception, a.checkpoint, a.changes, a.threads)
    except USER_ERRORS as e:
        fail("make eval", e)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
