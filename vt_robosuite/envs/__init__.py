"""vt_robosuite.envs: the visuo-tactile robosuite tasks, their gymnasium ids and scripted experts.

Importing this package is cheap (no robosuite/MuJoCo); ``vt_robosuite.envs.tasks`` imports the robosuite task classes
(which registers them with robosuite: ``robosuite.make("VTDoorOpen", ...)``).
"""
