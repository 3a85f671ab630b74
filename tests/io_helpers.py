"""Small writers of test files with known contents (for the reader tests)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np


def read_quietly(*args, **kwargs):
    """``slapsig.read`` with its warnings (role guesses, skipped channels) silenced."""
    import slapsig

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return slapsig.read(*args, **kwargs)


def write_tdms(path: Path, groups: dict, file_props: dict | None = None, segments: int = 1) -> Path:
    """Write ``{group: {channel: (data, properties)}}`` to a TDMS file,
    splitting every channel's data over ``segments`` segments."""
    from nptdms import ChannelObject, RootObject, TdmsWriter

    with TdmsWriter(str(path)) as w:
        for k in range(segments):
            objs = [RootObject(properties=file_props or {})] if k == 0 else []
            for g, chans in groups.items():
                for name, (data, props) in chans.items():
                    parts = np.array_split(np.asarray(data), segments)
                    objs.append(ChannelObject(g, name, parts[k], properties=props if k == 0 else {}))
            w.write_segment(objs)
    return path


def write_toml(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path
