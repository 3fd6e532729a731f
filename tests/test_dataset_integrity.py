"""Datasets verified (issue 18 item 4): a damaged or missing scene file is found (footer, chunk
CRCs, frames, sha256 against the manifest), re-recorded with its seeds into the same bytes by
``make dataset`` and by ``ensure_dataset``; the reader refuses it in one line naming the file and
the fix, or skips only it when asked; bad input to the dataset CLI fails in a short line."""
import json
import os
import shutil

import pytest

from conftest import assert_clean_failure, run_cli
from uwrl.data.record import DatasetError

NAME = "tiny_64x64"          # conftest's TINY_DATASET: no preset, a dataset recorded under its own name


@pytest.fixture
def copy(tiny_data_root, tmp_path):
    """A private copy of the session's recorded dataset (times kept, so its index stays valid):
    (root, dataset dir, manifest, {relative path: original bytes})."""
    d = tmp_path / NAME
    shutil.copytree(tiny_data_root / NAME, d)
    man = json.loads((d / "manifest.json").read_text())
    return tmp_path, d, man, {f["path"]: (d / f["path"]).read_bytes() for f in man["files"]}


def _chunk(d, rel, k):
    """(offset, body length) of the k-th chunk of a scene file, from the reader's index."""
    from uwrl.data.index import build_index

    return build_index(d)[rel]["chunks"][k]


def _make_dataset(root, capsys, *extra):
    from uwrl.cli.dataset import main

    rc = main([f"dataset={NAME}", f"root={root}", "progress=false", *extra])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_make_dataset_re_records_a_truncated_scene_into_the_same_bytes(copy, capsys):
    from uwrl.data.integrity import check_files

    root, d, man, orig = copy
    victim, other = man["files"][0]["path"], man["files"][-1]["path"]
    stamp = (d / other).stat().st_mtime_ns
    with open(d / victim, "r+b") as f:
        f.truncate(len(orig[victim]) * 6 // 10)
    rc, out, err = _make_dataset(root, capsys)
    assert rc == 0
    assert f"re-recorded 1 damaged scene file(s) ({victim})" in out, out
    assert f"{victim}: cut short: {len(orig[victim]) * 6 // 10} of {len(orig[victim])} bytes; no footer" in err, err
    assert "byte-identical" in err
    assert all((d / rel).read_bytes() == data for rel, data in orig.items())      # whole again, same bytes
    assert (d / other).stat().st_mtime_ns == stamp                              # the whole files left alone
    assert check_files(d, full=True) == []
    rc, out, _ = _make_dataset(root, capsys)
    assert rc == 0 and "up to date" in out and "verified" in out


def test_a_flipped_byte_inside_a_chunk_is_found_and_re_recorded(copy, capsys):
    from uwrl.data.integrity import check_files

    root, d, man, orig = copy
    victim = man["files"][1]["path"]
    off, length = _chunk(d, victim, 1)
    st = os.stat(d / victim)
    data = bytearray(orig[victim])
    data[off + 9 + length // 2] ^= 0x10                   # inside the chunk's compressed records
    (d / victim).write_bytes(bytes(data))
    os.utime(d / victim, ns=(st.st_atime_ns, st.st_mtime_ns))   # bit rot: size and time unchanged
    (dmg,) = check_files(d, full=True)
    assert dmg.rel == victim and f"chunk at byte {off} " in dmg.reason, dmg.reason
    assert dmg.frames_readable < dmg.frames_expected == man["files"][1]["frames"]
    rc, out, err = _make_dataset(root, capsys)
    assert rc == 0 and victim in out and f"chunk at byte {off} " in err
    assert (d / victim).read_bytes() == orig[victim]
    assert json.loads((d / "manifest.json").read_text())["repairs"][-1]["identical"] is True


def test_ensure_dataset_re_records_damaged_and_missing_scenes(copy, capsys):
    from uwrl.data.record import ensure_dataset
    from uwrl.data.settings import settings_from

    root, d, man, orig = copy
    flipped, gone = man["files"][0]["path"], man["files"][2]["path"]
    off, length = _chunk(d, flipped, 0)
    data = bytearray(orig[flipped])
    data[off + 9 + length - 20] ^= 0xFF                   # an ordinary write: the time changes
    (d / flipped).write_bytes(bytes(data))
    (d / gone).unlink()
    assert ensure_dataset(settings_from(man["config"]), root=root, progress=False) == d
    err = capsys.readouterr().err
    assert f"{flipped}: chunk at byte {off} " in err and f"{gone}: missing; re-recording it" in err, err
    assert all((d / rel).read_bytes() == b for rel, b in orig.items())


def test_reader_refuses_a_damaged_scene_in_one_line_naming_the_file_and_the_fix(copy):
    from uwrl.data.dataset import McapDataset

    root, d, man, orig = copy
    victim = man["files"][0]["path"]
    with open(d / victim, "r+b") as f:
        f.truncate(len(orig[victim]) // 2)
    with pytest.raises(DatasetError) as e:
        McapDataset(d, split="train")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{d / victim}: damaged scene file (cut short")
    assert f"of {man['files'][0]['frames']} frames readable" in msg
    assert f'make dataset DATASET={NAME} ARGS="root={root}" re-records it' in msg and "on_damaged='skip'" in msg
    with pytest.raises(DatasetError, match="damaged scene file"):            # a loose file is judged by its walk
        McapDataset([d / victim])


def test_skip_mode_names_the_scene_and_the_frames_lost_and_drops_only_it(copy, capsys):
    from uwrl.data.dataset import McapDataset

    root, d, man, orig = copy
    victim, gone = man["files"][0], man["files"][2]
    with open(d / victim["path"], "r+b") as f:
        f.truncate(len(orig[victim["path"]]) * 7 // 10)
    (d / gone["path"]).unlink()
    ds = McapDataset(d, on_damaged="skip")
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("uwrl: ")]
    assert len(lines) == 2, err
    assert f"{d / victim['path']}: damaged scene file" in err and f"skipped: {victim['frames']} frames lost" in err
    assert f"{d / gone['path']}: missing scene file; skipped: {gone['frames']} frames lost" in err
    assert len(ds) == man["frames_total"] - victim["frames"] - gone["frames"]
    seen = {ds.frame_info(i)["scene_seed"] for i in range(len(ds))}
    assert seen == {f["scene_seed"] for f in man["files"]} - {victim["scene_seed"], gone["scene_seed"]}
    assert ds[0]["rgb"].shape[0] == 3
    with pytest.raises(DatasetError, match="on_damaged must be error or skip"):
        McapDataset(d, on_damaged="ignore")


def test_a_whole_dataset_costs_the_reader_no_rescan(copy):
    from uwrl.data.dataset import McapDataset

    _, d, man, _ = copy
    ds = McapDataset(d)
    assert ds.rebuilt == [] and ds.damaged == [] and len(ds) == man["frames_total"]


# ------------------------------------------------------------------ bad input, as a user types it
def test_cli_check_only_names_the_damaged_file_and_exits_1(copy):
    root, d, man, orig = copy
    victim = man["files"][-1]["path"]
    with open(d / victim, "r+b") as f:
        f.truncate(len(orig[victim]) - 100)
    proc = run_cli("dataset", f"dataset={NAME}", f"root={root}", "check=true")
    out = assert_clean_failure(proc, str(d / victim), "damaged scene file", "cut short",
                               f'make dataset DATASET={NAME} ARGS="root={root}"')
    assert proc.returncode == 1 and "1 of 4 scene files" in out
    assert (d / victim).stat().st_size == len(orig[victim]) - 100          # check=true re-records nothing


def test_cli_unknown_dataset_fails_cleanly(tmp_path):
    assert_clean_failure(run_cli("dataset", "dataset=nosuch", f"root={tmp_path}"), "unknown dataset 'nosuch'", "known:")


def test_cli_unreadable_manifest_fails_cleanly(copy):
    root, d, _, _ = copy
    (d / "manifest.json").write_text('{"format": "uwrl.dataset", "files": [')
    assert_clean_failure(run_cli("dataset", f"dataset={NAME}", f"root={root}"), "unreadable manifest", "overwrite=true")


@pytest.mark.parametrize("args, words", [
    (["check=maybe"], ["check must be true or false"]),
    (["dataset.train_scenes=1"], ["no preset but a recorded dataset", "drop dataset.train_scenes=1"]),
])
def test_cli_bad_arguments_are_one_line(copy, capsys, args, words):
    root, _, _, _ = copy
    with pytest.raises(SystemExit) as e:
        _make_dataset(root, capsys, *args)
    assert e.value.code == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and all(w in err[0] for w in words), err
