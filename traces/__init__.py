"""Recorded sensor traces for the board: the imu-trace v1 format (traces.format), the
sensors' nominal constants (traces.sensors), a generator of the paper's experiments
(traces.generate, `python -m traces generate ...`), and a shipped standard set.

STANDARD: name -> Path of each shipped file: one synthetic trace per profile (static, robot,
hand-return, irregular, shuttle, shuttle-long, turn) and the four BROAD recordings under their own
names.  DEFAULT_TRACE: the robot profile (Fig. 3: every axis moves, rests between).
"""
from .standard_set import standard_paths as _standard_paths

STANDARD = _standard_paths()
DEFAULT_TRACE = STANDARD["robot"]

__all__ = ["STANDARD", "DEFAULT_TRACE"]
