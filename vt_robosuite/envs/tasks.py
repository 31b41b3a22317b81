"""Import every robosuite task class, registering them with robosuite (``robosuite.make("VTDoorOpen", ...)``).

robosuite registers environment classes through its metaclass when they are defined, so importing this module is
all it takes: ``import vt_robosuite.envs.tasks; robosuite.make("VTPush", ...)``.
"""

from vt_robosuite.envs.door_open import VTDoorOpen  # noqa: F401

__all__ = ["VTDoorOpen"]
