"""``make dataset DATASET=<name> [ARGS="..."]``: record a perception dataset into ``data/<name>/``.

Arguments are Hydra overrides of the composed config (``dataset=<name>`` and e.g.
``dataset.train_scenes=4``) plus this command's own keys:

* ``overwrite=true`` re-records a dataset that exists (needed when its settings changed);
* ``workers=N`` records N scenes at a time in separate processes (default 1: the data are the
  same for any N);
* ``root=DIR`` writes ``DIR/<name>/`` instead of ``data/<name>/`` ($UWRL_DATA_DIR also works);
* ``progress=false`` hides the progress bar;
* ``check=true`` only checks a recorded dataset: one line per damaged or missing scene file and
  exit 1, or exit 0 when every file is as recorded (nothing is re-recorded).

A dataset that exists with the same settings is checked file by file (size, sha256, footer,
chunk CRCs and frames against its manifest: uwrl.data.integrity) and only its damaged or missing
scene files are recorded again, with their seeds (the same bytes on the same machine); one line
names each. ``DATASET`` may also name a dataset recorded under another name (``dataset.name=``):
its manifest's settings are used. Bad input fails in one line.
"""
from __future__ import annotations

import json
import sys
import time

from uwrl.cli.common import CONF_DIR, USER_ERRORS, fail, known_options

_OWN = {"overwrite": False, "workers": 1, "root": None, "progress": True, "check": False}


def _bool(key: str, v: str) -> bool:
    if v.lower() in ("true", "1", "yes"):
        return True
    if v.lower() in ("false", "0", "no"):
        return False
    raise ValueError(f"{key} must be true or false (got {v!r}) (fix: {key}=true)")


def parse(argv: list[str]) -> tuple[dict, list[str]]:
    own, rest = dict(_OWN), []
    for a in argv:
        key, eq, value = a.lstrip("+").partition("=")
        if not eq or key not in own:
            rest.append(a)
        elif key in ("overwrite", "progress", "check"):
            own[key] = _bool(key, value)
        elif key == "workers":
            if not value.isdigit() or int(value) < 1:
                raise ValueError(f"workers must be an integer >= 1 (got {value!r}) (fix: workers=1)")
            own[key] = int(value)
        else:
            own[key] = value or None
    return own, rest


def compose(overrides: list[str]):
    from hydra.core.override_parser.overrides_parser import OverridesParser

    import uwrl.config as config

    known = ", ".join(known_options("dataset"))
    names = [o.split("=", 1)[1] for o in overrides if o.split("=", 1)[0].lstrip("+~") == "dataset" and "=" in o]
    if not names or not names[-1]:
        raise ValueError(f"no dataset given; known: {known} (fix: make dataset DATASET=<one of them>)")
    for o in OverridesParser.create().parse_overrides(overrides):
        if o.is_sweep_override():
            raise ValueError(f"{o.input_line}: one dataset at a time (fix: no comma lists / sweeps here)")
        group = o.get_key_element().lstrip("+~")
        if (CONF_DIR / group).is_dir() and o.get_value_element_as_str() not in known_options(group):
            raise ValueError(f"unknown {group} '{o.get_value_element_as_str()}'; known: {', '.join(known_options(group))} "
                             f"(fix: {group}=<one of the known names>)")
    cfg = config.compose_config(overrides)
    config.validate(cfg)
    return cfg


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return 0
    try:
        own, overrides = parse(argv)
    except ValueError as e:
        fail("make dataset", e)
    from uwrl.data.record import check_manifest, dataset_dir, ensure_dataset, refresh_dataset
    from uwrl.data.settings import settings_from

    try:
        settings = recorded_settings(overrides, own["root"])
        if settings is None:
            settings = settings_from(compose(overrides))
    except Exception as e:  # Hydra / OmegaConf / uwrl: the config is wrong
        fail("make dataset: config error", e)
    try:
        d = dataset_dir(settings.name, own["root"])
        if own["check"]:
            return check_only(settings, d)
        if (d / "manifest.json").is_file() and not own["overwrite"]:
            t0 = time.perf_counter()
            man, repaired = refresh_dataset(settings, d, full=True, progress=own["progress"])
            n = len(man["files"])
            if repaired:
                print(f"{d}: repaired: re-recorded {len(repaired)} damaged scene file(s) ({', '.join(x.rel for x in repaired)}), "
                      f"the other {n - len(repaired)} verified; {man['frames_total']} frames, content {man['content_hash'][:12]}")
            else:
                print(f"{d}: up to date ({man['frames_total']} frames, content {man['content_hash'][:12]}; {n} scene files, "
                      f"{man['bytes_total'] / 1e6:.1f} MB verified in {time.perf_counter() - t0:.1f} s); nothing to do "
                      f"(overwrite=true records it again)")
            return 0
        d = ensure_dataset(settings, root=own["root"], workers=own["workers"], progress=own["progress"],
                           overwrite=own["overwrite"])
        man = check_manifest(settings, d)
    except USER_ERRORS as e:
        fail("make dataset", e)
    except KeyboardInterrupt:
        print("make dataset: interrupted; nothing was kept (the partial recording is removed on the next run)",
              file=sys.stderr)
        return 130
    print(summary(man, d))
    return 0


def check_only(settings, d) -> int:
    """``check=true``: every byte of every scene file against the manifest, nothing re-recorded."""
    from uwrl.data.integrity import check_files
    from uwrl.data.record import DatasetError, check_manifest, repair_command

    if not (d / "manifest.json").is_file():
        raise DatasetError(f"{d}: no recorded dataset to check (fix: make dataset DATASET={settings.name} records it)")
    man = check_manifest(settings, d)
    t0 = time.perf_counter()
    damaged = check_files(d, full=True)
    if not damaged:
        print(f"{d}: every one of {len(man['files'])} scene files is as recorded ({man['bytes_total'] / 1e6:.1f} MB "
              f"checked in {time.perf_counter() - t0:.1f} s)")
        return 0
    for x in damaged[:4]:
        print(f"make dataset: {x}", file=sys.stderr)
    more = f" (and {len(damaged) - 4} more)" if len(damaged) > 4 else ""
    print(f"make dataset: {len(damaged)} of {len(man['files'])} scene files damaged or missing{more} "
          f"(fix: {repair_command(d)} re-records them)", file=sys.stderr)
    return 1


def recorded_settings(overrides: list[str], root):
    """The settings in the manifest of ``<root>/<name>`` when ``dataset=<name>`` is no preset but a
    recorded dataset (one made with ``dataset.name=<name>``); None for a preset."""
    import uwrl.components  # noqa: F401  (the backends' dataset schemas, for a manifest's settings)
    from uwrl.data.record import dataset_dir
    from uwrl.data.settings import settings_from

    names = [o.split("=", 1)[1] for o in overrides if o.split("=", 1)[0].lstrip("+~") == "dataset" and "=" in o]
    if not names or names[-1] in known_options("dataset"):
        return None
    path = dataset_dir(names[-1], root) / "manifest.json"
    if not path.is_file():
        return None
    others = [o for o in overrides if o.split("=", 1)[0].lstrip("+~") != "dataset"]
    if others:
        raise ValueError(f"{names[-1]} is no preset but a recorded dataset ({path}); its settings are its manifest's "
                         f"(fix: drop {others[0]}, or start from a preset: dataset=<preset> dataset.name=<new name>)")
    try:
        return settings_from(json.loads(path.read_text())["config"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: unreadable manifest ({type(e).__name__}) (fix: re-record it from its preset: "
                         f"make dataset DATASET=<preset> ARGS=\"dataset.name={names[-1]} overwrite=true ...\")") from None


def summary(man: dict, d) -> str:
    waters = man.get("water_frames") or {}
    rows = ["| split | scenes | sequences | frames | collisions |" + (" frames per water |" if waters else ""),
            "|---|---|---|---|---|" + ("---|" if waters else "")]
    for split, c in man["counts"].items():
        w = f" {', '.join(f'{k} {v}' for k, v in waters.get(split, {}).items())} |" if waters else ""
        rows.append(f"| {split} | {c['scenes']} | {c['sequences']} | {c['frames']} | {c['collisions']} |{w}")
    cam = man["camera"]
    stereo = f" (stereo baseline {cam['baseline']} m)" if "baseline" in cam else ""
    rows.append(f"\n{d}: {man['frames_total']} frames of {cam['width']}x{cam['height']}{stereo}, "
                f"{man['bytes_total'] / 1e6:.1f} MB, recorded in {man['record_seconds']:.0f} s "
                f"with {man['workers']} worker(s); content {man['content_hash'][:12]}")
    return "\n".join(rows)


if __name__ == "__main__":
    sys.exit(main())
