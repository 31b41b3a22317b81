"""Import every robosuite task class, registering them with robosuite (``robosuite.make("VTDoorOpen", ...)``).

robosuite registers environment classes through its metaclass when they are defined, so importing this module is
all it takes: ``import vt_robosuite.envs.tasks; robosuite.make("VTPush", ...)``.
"""

from vt_robosuite.envs.door_open import VTDoorOpen
from vt_robosuite.envs.peg_insertion import VTPegInsertion
from vt_robosuite.envs.pick import VTPick
from vt_robosuite.envs.push import VTPush

ROBOSUITE_NAMES = {"Push-v0": "VTPush", "DoorOpen-v0": "VTDoorOpen", "Pick-v0": "VTPick", "PegInsertion-v0": "VTPegInsertion"}

__all__ = ["VTDoorOpen", "VTPegInsertion", "VTPick", "VTPush", "ROBOSUITE_NAMES"]
