"""Rerun recordings of skill runs: the Recorder (write) and load_recording (read back)."""

from skilllang.record.frames import ArmFrame, CycleFrame, Surface
from skilllang.record.read import Event, Recording, ScalarSeries, load_recording
from skilllang.record.recorder import Recorder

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
