"""The simulated operator: a hand on the leader's handle, its senses, scripted and task-solving
behaviours, and a wrist IMU. It acts only through the leader, the IMU and the trigger."""

from acef.operator.hand import Hand, HandImpedance
from acef.operator.imu import SimulatedImu
from acef.operator.script import HandScript, ReactivePause, Segment, min_jerk
from acef.operator.scripted import ScriptedOperator

__all__ = [
    "Hand",
    "HandImpedance",
    "HandScript",
    "ReactivePause",
    "ScriptedOperator",
    "Segment",
    "SimulatedImu",
    "min_jerk",
]
