"""``make depth-table``: arguments, then uwrl.reports.depth_table."""
from __future__ import annotations

import uwrl.reports.depth_table as _suite

import argparse
import sys
from pathlib import Path
from uwrl.cli.common import USER_ERRORS, fail
from uwrl.jsonio import dump_json
from uwrl.reports.depth_table import build_table, build_tables, latest_runs, to_markdown, to_text


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="make depth-table", description=_suite.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="*", type=Path, help="run directories (default: the latest of each depth experiment)")
    p.add_argument("--outputs", type=Path, default=Path("outputs"), help="where to look for runs")
    p.add_argument("--out", type=Path, default=None, help="directory for table.md / table.json (default: <outputs>/depth_table)")
    a = p.parse_args(argv)
    try:
        tables = [build_table(a.runs)] if a.runs else build_tables(latest_runs(a.outputs))
    except USER_ERRORS as e:
        fail("depth-table", e, code=2)
    out = a.out or a.outputs / "depth_table"
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.md").write_text("\n".join(to_markdown(t) for t in tables))
    dump_json(out / "table.json", tables[0] if len(tables) == 1 else {"tables": tables}, indent=2)
    print("\n\n".join(to_text(t) for t in tables))
    print(f"written: {out / 'table.md'}, {out / 'table.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
