"""Rerun recordings of skill runs: the Recorder (write) and load_recording (read back)."""

from skilllang.record.frames import ArmFrame, CycleFrame, Surface

__all__ = [
    "ArmFrame",
    "CycleFrame",
    "Event",
    "Recorder",
    "Recording",
    "ScalarSeries",
    "Surface",
    "load_recording",
]

# Writer and reader load Rerun and pyarrow; the frames do not. The interpreter builds frames,
# so a run that records nothing (or a machine without Rerun) never imports them.
_LAZY = {"Recorder": "recorder", "Event": "read", "Recording": "read", "ScalarSeries": "read",
         "load_recording": "read"}


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"skilllang.record.{module}"), name)
