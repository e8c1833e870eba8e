"""Warp kernels of the environments: control, observations, rewards, resets, curriculum, randomisation."""
