# The from-scratch climbing recipe of the paper-design ablations (issue 8: the waist ablation and the CGCL r-sweep,
# every arm from scratch with one config and one budget). Source it and pass $CLIMB_SCRATCH_SET to train.py's --set:
#   . scripts/climb_scratch.sh && python train.py --task climb --num-envs 2048 --set $CLIMB_SCRATCH_SET \
#       train.iteration_budget=1710 [env.waist=false | env.fixed_radius=0.26]
# (gpu_session.sh gives every run scripts/train_base.sh's items itself; the recipe starts from them.)
# It is the shipped policy's lineage (docs/training.md) folded into one config from iteration 0, since that lineage
# changed its settings run by run:
#   train_base.sh's: action noise from 0.5 with a floor of 0.25 and an entropy bonus of 0.001, the penalties ramped
#   in from a tenth over 12,000 steps, the solver capped at 10 iterations;
#   weight assist: worlds start at half the weight, heavier after climbs (the CPU runs' "lighter robot");
#   only_positive_rewards off: the assist's runs trained with the clip off;
#   half the resets braced on the walls;
#   the averaged foot friction 0.85-0.975 (Isaac Gym's default averaging; "the grip");
#   32 walls per width (GPU chunk 7: four were too few);
#   the action noise capped down from 0.5 at iteration 1710 to 0.05 at 2310 (below the floor the cap wins), so
#   that the mean actions take over what the noise did ("the action noise on a falling cap"). GPU chunk 12 ran with
#   the cap at 3000-4000, which is the same 0.5 through iteration 1710, all that chunk trained; a CPU probe that
#   capped its arms' noise after 1710 saw their mean actions climb (docs/training.md, "GPU chunk 12").
. "$(dirname "${BASH_SOURCE[0]}")/train_base.sh"
CLIMB_SCRATCH_SET="$TRAIN_BASE_SET"
CLIMB_SCRATCH_SET="$CLIMB_SCRATCH_SET env.terrain_boxes=true env.weight_assist.enabled=true"
CLIMB_SCRATCH_SET="$CLIMB_SCRATCH_SET env.only_positive_rewards=false env.braced_start_share=0.5"
CLIMB_SCRATCH_SET="$CLIMB_SCRATCH_SET env.randomization.foot_friction=(0.85,0.975)"
CLIMB_SCRATCH_SET="$CLIMB_SCRATCH_SET env.wall_seeds=32 train.std_cap_schedule=(0.5,0.05,1710,2310)"
export CLIMB_SCRATCH_SET
