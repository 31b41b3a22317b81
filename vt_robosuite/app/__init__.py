"""The vt-slac application: online SLAC training, evaluation, comparison, recording and publishing.

It sits on top of both the environments (``vt_robosuite.envs``) and the learning core (``vt_slac``).
"""
