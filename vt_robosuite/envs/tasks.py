"""Import every robosuite task class of the registry, registering them with robosuite
(``robosuite.make("VTDoorOpen", ...)``).

robosuite registers environment classes through its metaclass when they are defined, so importing this module is
all it takes: ``import vt_robosuite.envs.tasks; robosuite.make("VTPush", ...)``.
"""

from vt_robosuite.envs.registration import TASKS, load

#: robosuite class name -> class, for every robosuite task of ``registration.TASKS``
ROBOSUITE_CLASSES = {spec.robosuite_class.rpartition(":")[2]: load(spec.robosuite_class)
                     for spec in TASKS.values() if spec.robosuite_class}

__all__ = ["ROBOSUITE_CLASSES"]
