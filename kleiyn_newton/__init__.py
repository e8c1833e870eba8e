"""kleiyn-newton: RL for the KLEIYN quadruped on NVIDIA Newton."""
