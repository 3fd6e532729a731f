"""The one topic -> schema table: what each kind of message is stored as.

Foxglove well-known protobuf schemas where one exists (so Foxglove and
`rerun mcap convert` understand the file); uwrl's own messages are JSON
with a JSON Schema stored in the file, so the file documents itself.
"""

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

RAW_IMAGE = "foxglove.RawImage"
COMPRESSED_IMAGE = "foxglove.CompressedImage"
POSE = "foxglove.PoseInFrame"
POSES = "foxglove.PosesInFrame"
TRANSFORM = "foxglove.FrameTransform"
SCENE = "foxglove.SceneUpdate"          # static geometry (obstacle boxes), once per episode
CALIBRATION = "foxglove.CameraCalibration"
LOG = "foxglove.Log"
STEP = "uwrl.Step"
SCALARS = "uwrl.Scalars"
EPISODE = "uwrl.Episode"
FRAME = "uwrl.DatasetFrame"             # one frame of a perception dataset (uwrl.data.format)

PROTOBUF = {
    cls.DESCRIPTOR.full_name: cls
    for cls in (RawImage, CompressedImage, PoseInFrame, PosesInFrame,
                FrameTransform, CameraCalibration, Log, SceneUpdate)
}

_OBJECT = {"type": "object"}
_NUMBERS = {"type": "array", "items": {"type": "number"}}
JSON_SCHEMAS = {
    STEP: {
        "type": "object",
        "required": ["episode", "step", "action", "reward", "done", "q_values", "extra"],
        "properties": {
            "episode": {"type": "integer"},
            "step": {"type": "integer"},
            "action": {"oneOf": [{"type": "number"}, _NUMBERS]},
            "reward": {"type": "number"},
            "done": {"type": "boolean"},
            "q_values": _NUMBERS,
            "extra": _OBJECT,
        },
    },
    SCALARS: {
        "type": "object",
        "required": ["frames", "values"],
        "properties": {
            "frames": {"type": "integer"},
            "values": {"type": "object", "additionalProperties": {"type": "number"}},
        },
    },
    EPISODE: {
        "type": "object",
        "required": ["episode", "kind", "event", "info"],
        "properties": {
            "episode": {"type": "integer"},
            "kind": {"enum": ["train", "eval"]},
            "event": {"enum": ["begin", "end"]},
            "info": _OBJECT,
        },
    },
    FRAME: {
        "type": "object",
        # what every backend's frame has; the rest is the backend's (underwater: water, command,
        # thrusters, eta, nu; further keys are allowed)
        "required": ["split", "scene_seed", "sequence", "frame", "time_s"],
        "properties": {
            "split": {"enum": ["train", "val", "test"]},
            "scene_seed": {"type": "integer"},
            "sequence": {"type": "integer"},
            "frame": {"type": "integer"},
            "water": {"type": "string"},
            "time_s": {"type": "number"},
            "command": _NUMBERS,          # surge m/s, yaw rate rad/s, heave rate m/s, held until the next frame
            "thrusters": {"type": "array", "items": _NUMBERS},   # per control step until the next frame
            "eta": _NUMBERS,
            "nu": _NUMBERS,
        },
    },
}

# Fixed topics of uwrl's own messages; images and poses take the caller's topic.
STEP_TOPIC = "/uwrl/step"
SCALARS_TOPIC = "/uwrl/scalars"
EPISODE_TOPIC = "/uwrl/episode"
LOG_TOPIC = "/uwrl/log"
FRAME_TOPIC = "/uwrl/frame"
TOPICS = {STEP_TOPIC: STEP, SCALARS_TOPIC: SCALARS, EPISODE_TOPIC: EPISODE, LOG_TOPIC: LOG, FRAME_TOPIC: FRAME}

# Tiny bookkeeping messages are written even when the size budget is spent.
ALWAYS_WRITTEN = frozenset({SCALARS, EPISODE, LOG})

# RawImage encoding -> (little-endian dtype, channels); shared by writer and reader.
RAW_ENCODINGS = {
    "mono8": (np.dtype("u1"), 1),
    "rgb8": (np.dtype("u1"), 3),
    "16UC1": (np.dtype("<u2"), 1),
    "32FC1": (np.dtype("<f4"), 1),
}
