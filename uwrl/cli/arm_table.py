"""``make arm-table``: arguments, then uwrl.reports.arm_table."""
from __future__ import annotations

import sys

import uwrl.reports.arm_table as report
from uwrl.cli.common import table_main


def main(argv: list[str] | None = None) -> int:
    return table_main("arm-table", report, report.plot_curves, "curves.png", argv)


if __name__ == "__main__":
    sys.exit(main())
