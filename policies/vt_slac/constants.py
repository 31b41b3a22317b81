"""Batch keys shared by the replay, the algorithm and the LeRobot glue.

A batch holds windows of T = S + 1 frames (S = ``SlacConfig.seq_len``) and the S transitions between them:

- ``IMAGES``          (B, T, 3, H, W) uint8 (encoders divide by 255)
- ``WRENCH``          (B, T, 6) float32, [Fx, Fy, Fz, Tx, Ty, Tz] in N and N m
- ``WRENCH_HISTORY``  (B, T, K, 6) float32, the K physics-rate wrench samples of each control step
- ``ACTIONS``         (B, S, A) float32, action ``t`` leads from frame ``t`` to frame ``t + 1``
- ``REWARDS``         (B, S, 1) float32
- ``DONES``           (B, S, 1) float32, 1 where frame ``t + 1`` is terminal (not a time-limit truncation)
"""

IMAGES = "images"
WRENCH = "wrench"
WRENCH_HISTORY = "wrench_history"
ACTIONS = "actions"
REWARDS = "rewards"
DONES = "dones"

#: optional: (B,) bool, True for a sequence drawn from the demonstrations (behaviour cloning applies to its windows)
IS_DEMO = "is_demo"
#: optional, with sequences of S + W frames (``SequenceReplay.sample_sequences``): (B, W) bool, window k (frames
#: k..k+S) ends on a stored transition; windows that do not are left out of every loss
WINDOW_VALID = "window_valid"
#: optional, with ``WINDOW_VALID``: (B,) long, the window of each sequence the model step trains on (where valid)
MODEL_WINDOW = "model_window"

FRAME_KEYS = (IMAGES, WRENCH, WRENCH_HISTORY)
TRANSITION_KEYS = (ACTIONS, REWARDS, DONES)
BATCH_KEYS = FRAME_KEYS + TRANSITION_KEYS

# Keys of the environment's observation dict (the gymnasium face of every vt_robosuite task).
OBS_PIXELS = "pixels"
OBS_WRENCH = "wrench"
OBS_WRENCH_HISTORY = "wrench_history"
OBS_AGENT_POS = "agent_pos"
