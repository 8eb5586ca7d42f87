#!/usr/bin/env bash
# Reproduces the README's results table, one command each, into out/paper/. Long: on a
# 2-core machine the qp-compare sweep takes about half a minute, the reduced-model
# push-sweep about half an hour of CPU, and the humanoid push-sweep about 15 minutes with
# 2 workers at the flags below (every sweep resumes if interrupted: run this script again).
# Pass extra sweep flags through SWEEP_ARGS, e.g.
# SWEEP_ARGS="--executor ray --ray-address ray://head:10001".
set -euo pipefail
out=${OUT:-out/paper}
sweep_args=${SWEEP_ARGS:-}

drake-handmpc bench-miqp --out "$out/table1_miqp"               # Table I
drake-handmpc qp-compare --out "$out/qp1_vs_qp2" $sweep_args     # Sec. V-B, 2,000,000 cases
drake-handmpc bench-mpc --out "$out/bench_mpc"                   # Stage-1 solve times
drake-handmpc demo --out "$out/fig5_demo"                        # Fig. 5, with the hand
drake-handmpc demo --no-hand --out "$out/fig5_demo_no_hand"      # the same push falls
# Fig. 4 per Stage-1 mode, at one gait phase: the default (capture mode, slack trigger),
# the DCM trigger, and the paper's Stage 1 with its best tuning found.
paper='{mpc: {terminal: none, slack_weight: 10000.0}, contact_planner: {slack_trigger_threshold: 0.0002, release_threshold: 0.0001}}'
dcm='{contact_planner: {trigger: dcm}}'
for mode in default dcm paper; do
    case $mode in default) stage1='{}';; dcm) stage1=$dcm;; paper) stage1=$paper;; esac
    drake-handmpc push-sweep --plant humanoid --phases 0.25 --force-max 640 --force-tol 20 \
        --stage1 "$stage1" --out "$out/fig4_humanoid_$mode" $sweep_args
    drake-handmpc push-sweep --plant lipm --phases 0.25 --force-max 400 --force-tol 10 \
        --stage1 "$stage1" --out "$out/fig4_lipm_$mode" $sweep_args
done
# All five gait phases, the default mode only.
drake-handmpc push-sweep --plant lipm --out "$out/fig4_lipm" $sweep_args
drake-handmpc push-sweep --plant humanoid --force-max 640 --force-tol 10 \
    --out "$out/fig4_humanoid" $sweep_args
