# The train.py --set items that every GPU chunk's run gets (scripts/gpu_session.sh) and that the from-scratch climbing
# recipe starts from (scripts/climb_scratch.sh), kept here once so that the two cannot drift apart. Source it.
# Bounded action noise with a floor (GPU chunk 2: without one it shrank to 0.036 and exploration stopped):
TRAIN_BASE_SET="train.actor.distribution_cfg.init_std=0.5 train.algorithm.entropy_coef=0.001"
TRAIN_BASE_SET="$TRAIN_BASE_SET train.actor.distribution_cfg.std_range=(0.25,1e6)"
# the solver cap of 10 (the default for new runs since; runs saved before ran at 20): 28 % faster climbing steps
TRAIN_BASE_SET="$TRAIN_BASE_SET env.sim.iterations=10"
# the penalties ramped in from a tenth of their weight over 12,000 steps
TRAIN_BASE_SET="$TRAIN_BASE_SET env.penalty_ramp_steps=12000 env.penalty_ramp_start=0.1"
export TRAIN_BASE_SET
