"""Perception datasets recorded from the simulators into MCAP (``dataset=<name>``, ``make dataset``).

* :mod:`uwrl.data.settings` -- what a dataset is (the ``dataset`` config group's schema);
* :mod:`uwrl.data.record` -- recording under a scripted policy, the manifest, ``ensure_dataset``;
* :mod:`uwrl.data.underwater`, :mod:`uwrl.data.quadrotor` -- the backends' parts (rig, policy, frame);
* :mod:`uwrl.data.format` -- the on-disk layout (topics, metadata, encodings);
* :mod:`uwrl.data.index` -- the cached random-access index;
* :mod:`uwrl.data.dataset` -- ``McapDataset``, the torch ``Dataset`` (frames, triplets, stereo pairs).

Imports are lazy so that the config schemas do not pull in torch.
"""
from __future__ import annotations

__all__ = ["DatasetSettings", "DatasetError", "ensure_dataset", "record_dataset", "McapDataset", "open_dataset"]

_WHERE = {"DatasetSettings": "settings", "DatasetError": "record", "ensure_dataset": "record",
          "record_dataset": "record", "McapDataset": "dataset", "open_dataset": "dataset"}


def __getattr__(name: str):
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f"uwrl.data.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'uwrl.data' has no attribute {name!r}")
