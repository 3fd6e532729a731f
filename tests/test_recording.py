"""RunRecorder -> RunReader round trips, the size budget, and killed-run recovery."""

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from uwrl.recording import RecordingError, RunReader, RunRecorder

H, W, T = 12, 16, 4  # image size, steps per episode


def _frames(ep, s):
    """Smooth images (so jpeg stays close) that differ per episode and step."""
    ramp = np.add.outer(np.arange(H) * 4, np.arange(W) * 3) + 10 * s + 40 * ep
    mono = ramp.astype(np.uint8)
    return {
        "/cam/mono": (mono, None),
        "/cam/rgb": (np.dstack([mono, mono // 2, 255 - mono]), None),
        "/cam/rgb_png": (np.dstack([mono, 255 - mono, mono // 3]), "png"),
        "/cam/rgb_jpeg": (np.dstack([mono, mono, mono // 2]), "jpeg"),
        "/cam/depth_png": ((ramp * 97).astype(np.uint16), "png"),
        "/cam/depth_f32": ((ramp / 7.0).astype(np.float32), None),
    }


def _write_run(path):
    """Two episodes; episode 1 leaves its marker times to the recorder's defaults."""
    expected = {}
    with RunRecorder(path, metadata={"run": {"exp": "test", "seed": "3"}}) as rec:
        rec.metadata("git", {"commit": "abc"})
        for ep in range(2):
            t0 = 1_000_000 * (ep + 1)
            marker = {"log_time_ns": t0} if ep == 0 else {}
            rec.begin_episode(ep, "train" if ep == 0 else "eval", {"seed": ep}, **marker)
            rows = {"q_values": [], "/vehicle/pose": [], "/arm/joints": []}
            for s in range(T):
                t = t0 + 100 * (s + 1)
                for topic, (img, enc) in _frames(ep, s).items():
                    rec.image(topic, t, img, encoding=enc)
                pos, quat = [s, ep, 0.5], [0.0, 0.0, np.sin(s / 4), np.cos(s / 4)]
                joints = np.arange(9.0).reshape(3, 3) + s
                rec.pose("/vehicle/pose", t, pos, quat)
                rec.poses("/arm/joints", t, joints)
                q = np.array([s, -s, 0.5 * ep])
                rec.step(t, ep, s, s % 3, 0.5 * s, s == T - 1, q_values=q, extra={"x": np.int64(s)})
                rows["q_values"].append(q)
                rows["/vehicle/pose"].append(pos + quat)
                rows["/arm/joints"].append(np.hstack([joints, np.tile([0, 0, 0, 1.0], (3, 1))]))
            end = {"log_time_ns": t0 + 100 * T} if ep == 0 else {}
            rec.end_episode(ep, {"success": ep == 1}, **end)
            rec.scalars(t0 + 100 * T + 1, 1000 * (ep + 1), {"train/loss": 1.0 / (ep + 1),
                                                         "eval/success_rate": float(ep)})
            expected[ep] = {k: np.array(v) for k, v in rows.items()}
        rec.log(9_000_000, "info", "done")
    return expected


def test_round_trip(tmp_path):
    path = tmp_path / "run.mcap"
    expected = _write_run(path)
    reader = RunReader(path)

    assert reader.metadata() == {"run": {"exp": "test", "seed": "3"}, "git": {"commit": "abc"}}
    assert reader.episodes() == [
        {"episode": 0, "kind": "train", "n_steps": T, "return": 3.0,
         "info": {"seed": 0, "success": False}},
        {"episode": 1, "kind": "eval", "n_steps": T, "return": 3.0,
         "info": {"seed": 1, "success": True}},
    ]
    topics = reader.topics()
    assert topics["/cam/rgb_png"] == ("foxglove.CompressedImage", 2 * T)
    assert topics["/cam/depth_f32"] == ("foxglove.RawImage", 2 * T)
    assert topics["/uwrl/step"] == ("uwrl.Step", 2 * T)

    for ep in range(2):
        got = reader.episode(ep)
        np.testing.assert_array_equal(got["step"], np.arange(T))
        np.testing.assert_array_equal(got["action"], np.arange(T) % 3)
        np.testing.assert_array_equal(got["reward"], 0.5 * np.arange(T))
        np.testing.assert_array_equal(got["done"], np.arange(T) == T - 1)
        np.testing.assert_array_equal(got["q_values"], expected[ep]["q_values"])
        np.testing.assert_allclose(got["/vehicle/pose"], expected[ep]["/vehicle/pose"])
        np.testing.assert_allclose(got["/arm/joints"], expected[ep]["/arm/joints"])
        assert got["/arm/joints"].shape == (T, 3, 7)
        for topic in _frames(ep, 0):
            want = np.stack([_frames(ep, s)[topic][0] for s in range(T)])
            assert got[topic].shape == want.shape and got[topic].dtype == want.dtype, topic
            if topic.endswith("jpeg"):
                assert np.abs(got[topic].astype(int) - want).mean() < 3, topic
            else:
                np.testing.assert_array_equal(got[topic], want, err_msg=topic)

    scalars = reader.scalars()
    np.testing.assert_array_equal(scalars["train/loss"][0], [1000, 2000])
    np.testing.assert_allclose(scalars["train/loss"][1], [1.0, 0.5])
    np.testing.assert_allclose(scalars["eval/success_rate"][1], [0.0, 1.0])


def test_bad_image_input_is_refused(tmp_path):
    with RunRecorder(tmp_path / "run.mcap") as rec:
        with pytest.raises(ValueError, match="fix"):
            rec.image("/cam", 0, np.zeros((4, 4), np.float64))
        with pytest.raises(ValueError, match="fix"):
            rec.image("/cam", 0, np.zeros((4, 4), np.uint16), encoding="jpeg")


def test_budget_drops_images_keeps_scalars(tmp_path):
    path = tmp_path / "run.mcap"
    img = np.zeros((32, 32, 3), np.uint8)  # ~3 kB a frame against a 20 kB budget
    with RunRecorder(path, budget_mb=0.02) as rec:
        rec.begin_episode(0, "train", log_time_ns=0)
        for t in range(1, 21):
            rec.image("/cam/rgb", t, img)
            rec.scalars(t, t, {"train/loss": t})
        rec.end_episode(0, log_time_ns=21)
        assert not rec.has_room(img.nbytes)
        written, dropped = rec.bytes_written, rec.dropped
    topics = RunReader(path).topics()
    assert 0 < topics["/cam/rgb"][1] < 20
    assert dropped == 20 - topics["/cam/rgb"][1]
    assert topics["/uwrl/scalars"][1] == 20
    assert topics["/uwrl/episode"][1] == 2
    assert written > 0.02e6 - img.nbytes


def _messages_in_complete_chunks(path, cut):
    """Ground truth from the full file's index: messages of chunks that end before the cut."""
    with open(path, "rb") as f:
        n = 0
        for ci in SeekingReader(f).get_summary().chunk_indexes:
            if ci.chunk_start_offset + ci.chunk_length <= cut:
                f.seek(ci.chunk_start_offset + 9)  # past opcode and record length
                chunk = Chunk.read(ReadDataStream(f))
                n += sum(isinstance(r, Message) for r in breakup_chunk(chunk))
        return n


def test_truncated_file_recovers_complete_chunks(tmp_path):
    full, cut_path = tmp_path / "full.mcap", tmp_path / "run.mcap"
    with RunRecorder(full, chunk_size=2048) as rec:
        rec.begin_episode(0, "train", log_time_ns=0)
        for s in range(60):
            rec.image("/cam/mono", s + 1, np.full((16, 16), s, np.uint8))
            rec.step(s + 1, 0, s, 0, float(s), False)
    data = full.read_bytes()
    cut = int(len(data) * 0.6)
    cut_path.write_bytes(data[:cut])

    with pytest.warns(UserWarning, match=r"recovered \d+ messages") as warned:
        reader = RunReader(cut_path)
    assert len(warned) == 1
    want = _messages_in_complete_chunks(full, cut)
    assert 0 < want < 121
    assert sum(n for _, n in reader.topics().values()) == want
    assert f"recovered {want} messages" in str(warned[0].message)
    ep = reader.episode(0)
    k = len(ep["step"])
    assert k > 0
    np.testing.assert_array_equal(ep["step"], np.arange(k))
    np.testing.assert_array_equal(ep["reward"], np.arange(k, dtype=float))
    np.testing.assert_array_equal(ep["/cam/mono"][:, 0, 0], np.arange(len(ep["/cam/mono"])))


@pytest.mark.parametrize("content", [None, b"not an mcap file at all"])
def test_unreadable_file_is_a_one_line_error(tmp_path, content):
    path = tmp_path / "run.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(RecordingError) as err:
        RunReader(path)
    msg = str(err.value)
    assert isinstance(err.value, ValueError)
    assert "\n" not in msg and str(path) in msg and "fix:" in msg


def test_unknown_episode_names_the_ones_present(tmp_path):
    path = tmp_path / "run.mcap"
    _write_run(path)
    with pytest.raises(RecordingError, match=r"pick one of: 0, 1"):
        RunReader(path).episode(7)
