"""Scene/episode seed ranges (DESIGN.md §7): train, validation and test never overlap.

Training draws from ``train``; anything tuned is tuned on ``val``; every reported figure is on
``test``. A split's first seed is the seed of its fixed evaluation set.
"""
SPLITS = {"train": (0, 1_000_000), "val": (1_000_000, 2_000_000), "test": (2_000_000, 3_000_000)}


def split_seed(split: str, offset: int = 0) -> int:
    if split not in SPLITS:
        raise ValueError(f"unknown split '{split}'; known: {', '.join(SPLITS)}")
    lo, hi = SPLITS[split]
    if not 0 <= offset < hi - lo:
        raise ValueError(f"seed offset {offset} is outside the {split} range (0..{hi - lo - 1})")
    return lo + offset
