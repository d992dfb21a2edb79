#!/usr/bin/env bash
# How docs/evidence/finetune_ab/ was made (2026-12-14, 2 cores, two stages at a time; ~2 h 30 min).
# Run from the repository root after `cargo build --release --bins`.
set -euo pipefail
L=target/release/launcher
E=docs/evidence/finetune_ab
A=runs/finetune_ab/thesis_recipe   # the chain's stages live here; the other arms link to them
mkdir -p $A

# The pre-trained agents (seed 2, 100 epochs per agent stage).
$L pipeline $E/chain.toml --run-dir $A --only diayn
$L pipeline $E/thesis_recipe.toml --run-dir $A --only retrain,distill,curriculum,profile

# Arm "thesis recipe". The DIAYN agent's two stages ran 300 epochs, the random agent's fine-tuning 200.
sed -e 's/^finetune = 100/finetune = 300/' -e 's/^herf = 100/herf = 300/' $E/thesis_recipe.toml > /tmp/thesis_recipe_300.toml
$L pipeline /tmp/thesis_recipe_300.toml --run-dir $A --only finetune_diayn,herf_diayn
sed -e 's/^finetune = 100/finetune = 200/' $E/thesis_recipe.toml > /tmp/thesis_recipe_200.toml
$L pipeline /tmp/thesis_recipe_200.toml --run-dir $A --only finetune_random
$L pipeline $E/thesis_recipe.toml --run-dir $A \
  --only herf_random,finetune_retrain,herf_retrain,finetune_curriculum,herf_curriculum

# Arms "fresh critics" and "learned α" on the same checkpoints.
for arm in fresh_critics learned_alpha; do
  mkdir -p runs/finetune_ab/$arm/seed2
  for s in diayn distill retrain curriculum; do ln -sfn "$PWD/$A/seed2/$s" runs/finetune_ab/$arm/seed2/$s; done
done
$L pipeline $E/fresh_critics.toml --run-dir runs/finetune_ab/fresh_critics \
  --only herf_diayn,finetune_diayn,herf_curriculum,finetune_curriculum
$L pipeline $E/learned_alpha.toml --run-dir runs/finetune_ab/learned_alpha \
  --only finetune_diayn,finetune_curriculum,finetune_random

# What the HERF dip is made of: the thesis-recipe HERF stage of the DIAYN agent, one change each.
H=$A/seed2/herf_diayn/config.toml   # its skill assignment is filled in: no rescoring
D=runs/finetune_ab/diagnostics
$L run --inline $H --run-dir $D/frozen --set train.epochs=5 --set sac.lr=0.0 --set sac.policy_lr=0.0 --set train.eval_episodes=4
$L run --inline $H --run-dir $D/policy_frozen --set train.epochs=10 --set sac.policy_lr=0.0
$L run --inline $H --run-dir $D/critics_frozen --set train.epochs=10 --set sac.lr=0.0 --set sac.policy_lr=0.0003
$L run --inline $H --run-dir $D/heaviest_action --set train.epochs=20 --set train.eval_action=heaviest
$L run --inline $H --run-dir $D/alpha_0.1 --set train.epochs=20 --set sac.alpha=0.1
$L run --inline $H --run-dir $D/alpha_learned --set train.epochs=20 --set sac.alpha=auto
$L run --inline $H --run-dir $D/policy_lr_3e-5 --set train.epochs=20 --set sac.policy_lr=0.00003
$L run --inline $H --run-dir $D/envs_25 --set train.epochs=20 --set train.envs_per_actor=25

# Skill selection by argmax-Q against the heaviest component (no training: 100 steps < min_replay).
for stage in finetune_diayn finetune_retrain finetune_curriculum herf_diayn herf_retrain herf_curriculum; do
  agent=${stage#*_}
  # The stage's config without its assignment, pointed at the agent's checkpoint: scored afresh.
  sed -e '/^\[\[finetune.assignment\]\]/,$d' -e "s#seed2/diayn/checkpoint#seed2/$agent/checkpoint#" \
    $A/seed2/${stage%_*}_diayn/config.toml > /tmp/$stage.toml
  for act in argmax_q heaviest; do
    $L run --inline /tmp/$stage.toml --run-dir $D/selection_${stage}_$act \
      --set train.epochs=1 --set train.steps_per_epoch=100 --set train.eval_action=$act
  done
done

for arm in thesis_recipe fresh_critics learned_alpha; do $L report $E/$arm.toml --run-dir runs/finetune_ab/$arm; done

# full_budget/: the early dip with the thesis-budget agents of docs/evidence/full_budget (seed 0),
# their pipeline stage configs (assignment filled in) in the pipeline directory given as the first
# argument (a copy of docs/evidence/full_budget run by the pipeline, as its README says).
S=${1:?usage: run.sh PIPELINE_DIR (the thesis-budget half_cheetah pipeline directory)}/seed0
F=runs/finetune_ab/full_budget
herf() { # herf ARM CONFIG EPOCHS SETS...
  local arm=$1 cfg=$2 n=$3; shift 3
  $L run --inline $cfg --run-dir $F/$arm --set train.epochs=$n --set train.eval_every=5 --set train.log_mcap=false "$@"
}
HD=$S/herf_diayn/config.toml
herf herf_diayn/thesis_recipe $HD 20
herf herf_diayn/thesis_recipe_every_epoch $HD 6 --set train.eval_every=1
herf herf_diayn/no_learning $HD 20 --set sac.lr=0.0 --set sac.policy_lr=0.0 --set train.eval_episodes=2
herf herf_diayn/policy_frozen $HD 20 --set sac.policy_lr=0.0
herf herf_diayn/policy_frozen_alpha_0.1 $HD 20 --set sac.policy_lr=0.0 --set sac.alpha=0.1
herf herf_diayn/critics_frozen $HD 20 --set sac.lr=0.0 --set sac.policy_lr=0.0003
herf herf_diayn/alpha_0.1 $HD 20 --set sac.alpha=0.1
herf herf_diayn/alpha_learned $HD 20 --set sac.alpha=auto
herf herf_diayn/heaviest_action $HD 20 --set train.eval_action=heaviest
herf herf_diayn/lr_3e-5 $HD 20 --set sac.lr=0.00003 --set sac.policy_lr=0.00003
herf herf_diayn/lr_1e-5 $HD 20 --set sac.lr=0.00001 --set sac.policy_lr=0.00001
herf herf_diayn/lr_1e-5_100_epochs $HD 100 --set train.eval_every=10 --set sac.lr=0.00001 --set sac.policy_lr=0.00001
# The curriculum agent: the herf_diayn config pointed at its checkpoint, scored afresh by the first run.
sed -e '/^\[\[finetune.assignment\]\]/,$d' -e "s#seed0/diayn/checkpoint#seed0/curriculum/checkpoint#" $HD > /tmp/herf_curriculum.toml
herf herf_curriculum/thesis_recipe /tmp/herf_curriculum.toml 20
HC=$F/herf_curriculum/thesis_recipe/config.toml
herf herf_curriculum/thesis_recipe_every_epoch $HC 6 --set train.eval_every=1
herf herf_curriculum/thesis_recipe_60_epochs $HC 60
herf herf_curriculum/no_learning $HC 20 --set sac.lr=0.0 --set sac.policy_lr=0.0 --set train.eval_episodes=2
herf herf_curriculum/policy_frozen $HC 20 --set sac.policy_lr=0.0
herf herf_curriculum/critics_frozen $HC 20 --set sac.lr=0.0 --set sac.policy_lr=0.0003
herf herf_curriculum/critic_warmup_20 $HC 60 --set finetune.critic_warmup_epochs=20
# Fine-tuning alone: the curriculum agent on run+8, the DIAYN agent's skill 9 on running.
sed -e '/^\[\[finetune.assignment\]\]/,$d' -e 's/^task = .*/task = "run+8"/' $S/finetune_curriculum/config.toml > /tmp/ft_cur_run8.toml
ft() { local arm=$1 cfg=$2 n=$3; shift 3; $L run --inline $cfg --run-dir $F/$arm --set train.epochs=$n --set train.eval_every=1 --set train.log_mcap=false "$@"; }
ft finetune_curriculum_run+8/thesis_recipe /tmp/ft_cur_run8.toml 20
FD=$S/finetune_diayn/config.toml
ft finetune_diayn/alpha_0.1 $FD 20 --set sac.alpha=0.1
ft finetune_diayn/alpha_learned $FD 20 --set sac.alpha=auto
ft finetune_diayn/critic_warmup_5 $FD 25 --set finetune.critic_warmup_epochs=5
ft finetune_diayn/critic_warmup_5_alpha_0.1 $FD 25 --set finetune.critic_warmup_epochs=5 --set sac.alpha=0.1
# finetune_diayn/thesis_recipe_first_25, finetune_{curriculum,retrain}_env_first_*: the first lines of
# the full-budget stages' metrics.jsonl. Plots:
$L plot $F/herf_curriculum/{thesis_recipe_60_epochs,critic_warmup_20,policy_frozen,critics_frozen,no_learning} --out $F/herf_curriculum.svg
$L plot $F/herf_diayn/{thesis_recipe,lr_1e-5_100_epochs,policy_frozen,critics_frozen,no_learning,alpha_0.1,alpha_learned} --out $F/herf_diayn.svg
$L plot $F/finetune_diayn/{thesis_recipe_first_25,alpha_0.1,alpha_learned,critic_warmup_5} --metric eval/return --metric charts/entropy --out $F/finetune_diayn.svg
# Each HERF task fine-tuned alone (mode finetune on that task, from the agent's best skill for it,
# the skill the HERF stage's own scoring chose; CLAD-pytorch's `single_skill` HERF), 20 epochs.
tasks_apart() { # tasks_apart AGENT "TASK:SKILL ..."
  for ts in $2; do
    t=${ts%:*} z=${ts#*:}
    sed -e '/^\[\[finetune.assignment\]\]/,$d' -e "s/^task = .*/task = \"$t\"/" $S/finetune_$1/config.toml > /tmp/alone.toml
    printf '[[finetune.assignment]]\nskill = %s\nsource = %s\ntask = "%s"\n' $z $z $t >> /tmp/alone.toml
    herf herf_$1/tasks_apart/$t /tmp/alone.toml 20
  done
}
tasks_apart curriculum "run+8:9 run+6:9 run+4:9 run+2:9 run-2:42 run-4:42 run-6:42 run-8:42 flip+8:38 flip+6:38 flip+4:38 flip+2:40 flip-8:40 flip-6:40 flip-4:40 flip-2:40 stand+90:1 stand+60:12 stand+120:1 stand-90:33 stand-60:9 hop+90:1 hop+60:12 hop-90:14 hop-60:9"
tasks_apart diayn "run+8:9 run+6:9 run+4:9 run+2:9 run-2:38 run-4:38 run-6:38 run-8:38 flip+8:38 flip+6:38 flip+4:38 flip+2:38 flip-8:38 flip-6:38 flip-4:38 flip-2:38 stand+90:20 stand+60:12 stand+120:20 stand-90:2 stand-60:13 hop+90:20 hop+60:12 hop-90:9 hop-60:9"
