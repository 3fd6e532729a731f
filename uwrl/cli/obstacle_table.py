"""``make obstacle-table``: arguments, then uwrl.reports.obstacle_table."""
from __future__ import annotations

import sys

import uwrl.reports.obstacle_table as report
from uwrl.cli.common import table_main


def main(argv: list[str] | None = None) -> int:
    return table_main("obstacle-table", report, report.plot_rewards, "reward_curves.png", argv)


if __name__ == "__main__":
    sys.exit(main())
