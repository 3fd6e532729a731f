"""What every entry point shares: where the configs are, and bad input as one line."""
from __future__ import annotations

import os
import re
import sys
import traceback

from uwrl.paths import CONF_DIR  # noqa: E402,F401  (the entry points' config tree)
from uwrl.registry import RegistryError

USER_ERRORS = (ValueError, RegistryError, FileNotFoundError, FloatingPointError, NotImplementedError)


from uwrl.paths import known_options  # noqa: E402,F401  (the options of a config group)


def one_line(exc: BaseException) -> str:
    """Condense a Hydra/OmegaConf/uwrl exception into one line that names the fix."""
    msg = str(exc).strip()
    m = re.search(r"Could not find '([\w/]+)/([^']+)'", msg)
    if m:
        group, name = m.groups()
        return (f"unknown {group} '{name}'; known: {', '.join(known_options(group))} "
                f"(fix: {group}=<one of the known names>)")
    first = msg.splitlines()[0] if msg else type(exc).__name__
    cause = exc.__cause__ or exc.__context__
    if cause is not None and str(cause).strip():
        detail = str(cause).strip().splitlines()[0]
        if detail not in first:
            first = f"{first.rstrip('.')}: {detail}"
    if "not in struct" in first or "not in '" in first:
        first += " (fix: check the key's spelling; `python -m uwrl.cli.train --cfg job` prints the config)"
    elif "could not be converted" in first or "Value '" in first:
        first += " (fix: give the key a value of its declared type)"
    return first


def fail(prefix: str, exc: BaseException, code: int = 2) -> None:
    """Print ``prefix: <one line>`` (the traceback only with UWRL_DEBUG=1) and exit."""
    if os.environ.get("UWRL_DEBUG"):
        traceback.print_exception(exc)
    print(f"{prefix}: {one_line(exc)}", file=sys.stderr)
    raise SystemExit(code)


def table_main(name: str, report, plot, plot_file: str, argv: list[str] | None) -> int:
    """``make <name>``: ``report``'s build_table on ``--outputs``, written as table.md, table.json
    and ``plot(table, path)``'s PNG under ``--out`` (default ``<outputs>/<name with _>``)."""
    import argparse
    from pathlib import Path

    from uwrl.jsonio import dump_json

    p = argparse.ArgumentParser(prog=f"make {name}", description=report.__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--outputs", type=Path, default=Path("outputs"))
    default = name.replace("-", "_")
    p.add_argument("--out", type=Path, default=None, help=f"default: <outputs>/{default}")
    a = p.parse_args(argv)
    try:
        table = report.build_table(a.outputs)
    except USER_ERRORS as e:
        fail(name, e, code=2)
    out = a.out or a.outputs / default
    out.mkdir(parents=True, exist_ok=True)
    md = report.to_markdown(table)
    (out / "table.md").write_text(md)
    dump_json(out / "table.json", table, indent=2)
    plotted = plot(table, out / plot_file)
    print(md)
    print(f"written: {out / 'table.md'}, {out / 'table.json'}" + (f", {out / plot_file}" if plotted else ""))
    return 0
