"""``make arm-table``: arguments, then uwrl.reports.arm_table."""
from __future__ import annotations

import uwrl.reports.arm_table as _suite

import argparse
import sys
from pathlib import Path
from uwrl.cli.common import USER_ERRORS, fail
from uwrl.jsonio import dump_json
from uwrl.reports.arm_table import build_table, plot_curves, to_markdown


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="make arm-table", description=_suite.__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--outputs", type=Path, default=Path("outputs"))
    p.add_argument("--out", type=Path, default=None, help="default: <outputs>/arm_table")
    a = p.parse_args(argv)
    try:
        table = build_table(a.outputs)
    except USER_ERRORS as e:
        fail("arm-table", e, code=2)
    out = a.out or a.outputs / "arm_table"
    out.mkdir(parents=True, exist_ok=True)
    md = to_markdown(table)
    (out / "table.md").write_text(md)
    dump_json(out / "table.json", table, indent=2)
    plotted = plot_curves(table, out / "curves.png")
    print(md)
    print(f"written: {out / 'table.md'}, {out / 'table.json'}" + (f", {out / 'curves.png'}" if plotted else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
