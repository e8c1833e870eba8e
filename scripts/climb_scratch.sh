# The from-scratch climbing recipe of the paper-design ablations (issue 8: the waist ablation and the CGCL r-sweep,
# every arm from scratch with one config and one budget). Source it, then pass $CLIMB_SCRATCH_SET to train.py's --set
# (or to gpu_session.sh's CLIMB_SET / WALK_SET) after gpu_session.sh's own items (noise from 0.5 with a floor of 0.25,
# entropy bonus 0.001, penalty ramp, solver cap 10):
#   . scripts/climb_scratch.sh && python train.py --task climb --set $CLIMB_SCRATCH_SET [env.waist=false ...]
# It is the shipped policy's lineage (docs/training.md) folded into one config from iteration 0, since that lineage
# changed its settings run by run:
#   weight assist: worlds start at half the weight, heavier after climbs (the CPU runs' "lighter robot");
#   only_positive_rewards off: the assist's runs trained with the clip off;
#   half the resets braced on the walls;
#   the averaged foot friction 0.85-0.975 (Isaac Gym's default averaging; "the grip");
#   32 walls per width (GPU chunk 7: four were too few);
#   the action noise held at 0.25-0.5 (the floor) to iteration 3000, then capped down to 0.05 by 4000, so that the
#   mean actions take over what the noise did ("the action noise on a falling cap").
CLIMB_SCRATCH_SET="env.terrain_boxes=true env.weight_assist.enabled=true env.only_positive_rewards=false"
CLIMB_SCRATCH_SET="$CLIMB_SCRATCH_SET env.braced_start_share=0.5 env.randomization.foot_friction=(0.85,0.975)"
CLIMB_SCRATCH_SET="$CLIMB_SCRATCH_SET env.wall_seeds=32 train.std_cap_schedule=(0.5,0.05,3000,4000)"
export CLIMB_SCRATCH_SET
