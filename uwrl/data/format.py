"""The on-disk layout of a uwrl perception dataset: one place for topics, metadata and encodings.

``data/<name>/`` holds ``manifest.json`` (what was generated, with which config, counts, versions
and a content hash), ``index.json`` (the reader's random-access index, rebuilt when a file
changes) and one MCAP per scene: ``<split>/scene_<seed>.mcap``, written by the project's
:class:`~uwrl.recording.RunRecorder` (Foxglove protobuf schemas, zstd chunks).

Each MCAP starts with a ``uwrl.dataset`` metadata record (format, version, split, scene seed,
camera size, intrinsics K, stereo baseline, encodings, water types with beta / veiling light, the
dataset config). Every frame is a set of messages with one log time (all of a frame's messages
share it; frames of a file have distinct, increasing log times):

=============================  ===========================  ====================================
topic                          schema                       content
=============================  ===========================  ====================================
/camera/left/image             foxglove.CompressedImage     underwater RGB (png | jpeg; RawImage
                               (or RawImage rgb8)           rgb8 for image_encoding=raw)
/camera/left/image_clean       same                         clean render (no water)
/camera/right/image            same                         underwater RGB of the right camera
/camera/left/depth             CompressedImage png 16-bit   planar z-depth, mm, 0 = nothing hit
                               (or RawImage 32FC1)          (32FC1: metres, +inf = nothing hit)
/camera/left/range             same                         distance along each pixel's ray
/camera/left/transmission      same                         t of the reference channel (x 65535 in
                                                            16 bits; 32FC1: t)
/camera/left/calibration       foxglove.CameraCalibration   K (P = [K | 0])
/camera/right/calibration      foxglove.CameraCalibration   K, P[0, 3] = -fx * baseline (ROS)
/vehicle/pose                  foxglove.PoseInFrame         CO in NED, quaternion body FRD -> NED
/camera/left/pose              foxglove.PoseInFrame         optical centre in NED, optical -> NED
/uwrl/frame                    uwrl.DatasetFrame (JSON)     split, scene, sequence, frame, water,
                                                            time, command, thrusters, eta, nu
=============================  ===========================  ====================================

A backend with one camera and no water (the quadrotor, :mod:`uwrl.data.quadrotor`) writes the left
camera's image (its plain render), depth, calibration and pose, the vehicle pose and ``/uwrl/frame``
(with its own fields: the label, the command, the clearance), and names the topics its frames
require in the metadata's ``required_topics`` (a JSON list; absent: :data:`REQUIRED`).

The optical frame is OpenCV's (x right, y down, z forward); the right camera is the left one
moved ``baseline`` along body +y (starboard) = optical +x, with the same orientation and K (a
rectified pair: a point at depth Z appears ``fx * baseline / Z`` pixels further left in it).
The ``/uwrl/frame`` message is written last, so a frame is complete when it and every topic above
it is present.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

FORMAT = "uwrl.dataset"
VERSION = 1
META = "uwrl.dataset"                   # metadata record name

IMAGE = "/camera/left/image"
IMAGE_CLEAN = "/camera/left/image_clean"
IMAGE_RIGHT = "/camera/right/image"
DEPTH = "/camera/left/depth"
RANGE = "/camera/left/range"
TRANSMISSION = "/camera/left/transmission"
CALIB_LEFT = "/camera/left/calibration"
CALIB_RIGHT = "/camera/right/calibration"
VEHICLE_POSE = "/vehicle/pose"
CAMERA_POSE = "/camera/left/pose"
FRAME = "/uwrl/frame"

#: a frame is usable when all of these are present (the calibration repeats the file's metadata)
REQUIRED = (IMAGE, IMAGE_CLEAN, IMAGE_RIGHT, DEPTH, RANGE, TRANSMISSION, VEHICLE_POSE, CAMERA_POSE, FRAME)
REQUIRED_KEY = "required_topics"        # metadata key: a backend's own REQUIRED (JSON list)


def required_topics(meta: dict | None) -> tuple[str, ...]:
    """The topics a frame of a file with metadata ``meta`` needs."""
    if meta and REQUIRED_KEY in meta:
        return tuple(json.loads(meta[REQUIRED_KEY]))
    return REQUIRED

MM = 1000.0            # png16 depth / range units per metre
T_SCALE = 65535.0      # png16 transmission units per 1


def encode_distance(d: np.ndarray, encoding: str) -> np.ndarray:
    """Depth or range (H, W) float m (inf = nothing hit) -> the array RunRecorder stores."""
    d = np.asarray(d, np.float32)
    if encoding == "raw32":
        return d
    ok = np.isfinite(d)
    return np.where(ok, np.clip(np.rint(np.where(ok, d, 0.0) * MM), 1, 65535), 0).astype(np.uint16)


def decode_distance(a: np.ndarray) -> np.ndarray:
    """Stored depth / range -> float32 metres, +inf where nothing was hit."""
    if a.dtype == np.uint16:
        out = a.astype(np.float32) / np.float32(MM)
        out[a == 0] = np.inf
        return out
    return np.asarray(a, np.float32)


def encode_transmission(t: np.ndarray, encoding: str) -> np.ndarray:
    t = np.asarray(t, np.float32)
    if encoding == "raw32":
        return t
    return np.clip(np.rint(t * T_SCALE), 0, 65535).astype(np.uint16)


def decode_transmission(a: np.ndarray) -> np.ndarray:
    if a.dtype == np.uint16:
        return a.astype(np.float32) / np.float32(T_SCALE)
    return np.asarray(a, np.float32)


# -- where datasets live, and what a bad one raises
DATA_DIR = Path(__file__).resolve().parents[2] / "data"


class DatasetError(ValueError):
    """A dataset that cannot be used as asked; the message names the file and the fix."""


def dataset_dir(name: str, root: str | Path | None = None) -> Path:
    """``<root>/<name>``; root defaults to $UWRL_DATA_DIR, else the repository's ``data/``."""
    base = Path(root) if root is not None else Path(os.environ.get("UWRL_DATA_DIR", DATA_DIR))
    return base / name


def repair_command(d: Path) -> str:
    """The command that re-records the damaged or missing scene files of dataset directory ``d``."""
    d = Path(d)
    default = dataset_dir(d.name)
    root = "" if d.resolve() == default.resolve() else f' ARGS="root={d.parent}"'
    return f"make dataset DATASET={d.name}{root}"
