"""Motion cueing for a motion platform: classical washout with tilt coordination,
a 6-DOF hexapod and vestibular perception (docs/motion.md).

Pure signal processing on the model's output rows: ``Cue.step(row)`` is the one
per-step function that ``singletrack cue`` (offline) and ``serve --motion``
(live) both call, so their cues are the same numbers.
"""

from .cue import CUE_COLUMNS, Cue, CueSettings, head_position
from .perception import PerceptionParams
from .platform import Platform, load_platform
from .washout import WashoutParams

__all__ = [
    "CUE_COLUMNS",
    "Cue",
    "CueSettings",
    "PerceptionParams",
    "Platform",
    "WashoutParams",
    "head_position",
    "load_platform",
]
