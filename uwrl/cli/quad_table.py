"""``make quad-table``: arguments, then uwrl.reports.quad_table."""
from __future__ import annotations

import sys

import uwrl.reports.quad_table as report
from uwrl.cli.common import table_main


def main(argv: list[str] | None = None) -> int:
    return table_main("quad-table", report, report.plot_distances, "distances.png", argv)


if __name__ == "__main__":
    sys.exit(main())
