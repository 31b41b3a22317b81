"""The tiny SLAC and schedule that the end-to-end tests of `vt-slac train` and `vt-slac compare` run on ToyReach."""

# A SLAC small enough for ~20 updates/s on one core, and a schedule that reaches every phase within 300 steps:
# 100 random steps (2 ToyReach episodes), 10 model pre-training updates, then one paired update per env step.
TINY = [
    "camera_size=32", "model_batch_size=4", "ac_batch_size=16", "ac_windows_per_sequence=4", "seq_len=4",
    "feature_dim=16", "z1_dim=8", "z2_dim=16", "latent_hidden_dim=32", "image_feature_dim=32", "ac_hidden_dim=32",
    "conv_channels=4,8,8,8", "decoder_channels=16,8,8,4", "lstm_hidden_dim=8", "tactile_feature_dim=8",
    "initial_random_steps=100", "pretrain_model_updates=10", "update_every=1", "eval_every_episodes=2",
    "eval_episodes=2", "baseline_episodes=2", "checkpoint_every_steps=100", "replay_capacity=1000",
]
SETS = [arg for item in TINY for arg in ("--set", item)]
