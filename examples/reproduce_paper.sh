#!/usr/bin/env bash
# Reproduces the README's results table, one command each, into out/paper/. Long: on a
# 2-core machine with 2 workers the qp-compare sweep takes about half a minute, the
# reduced model's seven push sweeps about 27 minutes and the humanoid's twenty-four
# about 8.7 hours
# (every sweep resumes if interrupted: run this script again).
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
# Fig. 4 under the push protocol (five gait phases, the 0 / 1 / 2-step walls, with the hand,
# the strongest stepping-only baseline and the paper-like one), on both plants and in four
# Stage-1 modes: the default (capture mode, slack trigger, the hand's runs on the
# conservative polygon), the same with the hand's runs on the strongest baseline's real
# foot (ours; its hand cases only), the DCM trigger (its hand cases only: with the hand
# disabled the contact planner is inert, so the default's baselines are its baselines) and
# the paper's Stage 1 (terminal none). The flags are those of the results committed under
# docs/results/.
for mode in default real_foot dcm paper_stage1; do
    polygon=conservative
    case $mode in
        default) stage1='{}'; baselines=both;;
        real_foot) stage1='{}'; baselines=none; polygon=real;;
        dcm) stage1='{contact_planner: {trigger: dcm}}'; baselines=none;;
        paper_stage1) stage1='{mpc: {terminal: none}}'; baselines=both;;
    esac
    drake-handmpc push-sweep --plant lipm --force-max 400 --force-tol 25 --grid-points 2 \
        --stage1 "$stage1" --baselines $baselines --hand-polygon $polygon \
        --out "$out/fig4_lipm_$mode" $sweep_args
    drake-handmpc push-sweep --plant humanoid --force-max 480 --force-tol 30 --grid-points 2 \
        --stage1 "$stage1" --baselines $baselines --hand-polygon $polygon \
        --out "$out/fig4_humanoid_$mode" $sweep_args
done
# The reduced model with the walking-path term (ours; every run, the no-hand ones too).
drake-handmpc push-sweep --plant lipm --force-max 400 --force-tol 25 --grid-points 2 \
    --stage1 '{mpc: {lateral_path_weight: 10000}}' \
    --out "$out/fig4_lipm_lateral_path" $sweep_args
# The humanoid with the walking-path term (ours; every run).
drake-handmpc push-sweep --plant humanoid --force-max 480 --force-tol 30 --grid-points 2 \
    --stage1 '{mpc: {lateral_path_weight: 10000}}' \
    --out "$out/fig4_humanoid_lateral_path" $sweep_args
# The option sweeps below run the hand's cases only; the table takes the default's no-hand
# cases for them, cell by cell.
hand_sweep() {  # plant, the folder's suffix, then the sweep's --stage1 / --set flags
    local plant=$1 suffix=$2
    shift 2
    case $plant in
        lipm) limits='--force-max 400 --force-tol 25';;
        humanoid) limits='--force-max 480 --force-tol 30';;
    esac
    drake-handmpc push-sweep --plant "$plant" $limits --grid-points 2 "$@" \
        --baselines none --out "$out/fig4_${plant}_$suffix" $sweep_args
}
# The humanoid with the in-contact force plan kept to 0.7 of each candidate's mu (ours).
hand_sweep humanoid margin07 --stage1 '{contact_planner: {contact_friction_margin: 0.7}}'
# The humanoid with three options of the hand and the controller (ours): the measured hand
# force in the whole-body QP's dynamics, a faster guarded approach, and the feedback's cone
# limit.
hand_sweep humanoid force_in_dynamics --set '{whole_body: {feedback_force_in_dynamics: measured}}'
hand_sweep humanoid guard5 --set '{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}}'
hand_sweep humanoid cone08 --set '{whole_body: {feedback_cone_fraction: 0.8}}'
for plant in lipm humanoid; do
    # The force cost's kappa at 0.3 instead of 1.0.
    hand_sweep $plant kappa03 --stage1 '{contact_planner: {kappa: 0.3}}'
    # Stage 1 on the real foot while no candidate is within the hand's reach (ours).
    hand_sweep $plant out_of_reach --stage1 '{mpc: {out_of_reach_polygon_scale: 0.9}}'
done
# The humanoid with kappa at 0.5.
hand_sweep humanoid kappa05 --stage1 '{contact_planner: {kappa: 0.5}}'
# The humanoid with the hand's axis turned into the wall (ours).
hand_sweep humanoid hand_axis --set '{whole_body: {hand_axis: {enabled: true}}}'
# The humanoid with the body's angular momentum about its CoM damped while the hand is in
# play (ours): alone, with the measured hand force in the QP's dynamics, with kappa 0.3, and
# with the measured force and kappa 0.3, the weight at 3000, or the faster guarded approach
# (and with the hand's axis task as well).
hand_sweep humanoid angular_momentum \
    --set '{whole_body: {angular_momentum: {enabled: true, weight: 10000}}}'
hand_sweep humanoid angular_momentum_measured --set \
    '{whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 10000}}}'
hand_sweep humanoid angular_momentum_kappa03 --stage1 '{contact_planner: {kappa: 0.3}}' \
    --set '{whole_body: {angular_momentum: {enabled: true, weight: 10000}}}'
hand_sweep humanoid angular_momentum_measured_kappa03 \
    --stage1 '{contact_planner: {kappa: 0.3}}' --set \
    '{whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 10000}}}'
hand_sweep humanoid angular_momentum_measured_w3000 --set \
    '{whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 3000}}}'
hand_sweep humanoid angular_momentum_measured_guard5 --set \
    '{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}, whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 10000}}}'
hand_sweep humanoid angular_momentum_measured_guard5_axis --set \
    '{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}, whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 10000}, hand_axis: {enabled: true}}}'
# The same three options with the angular momentum task also offered off the hand, from
# 0.04 m^2/s per kg (ours), with the strongest baseline's cases too: the robot without a
# hand gets the task as well.
drake-handmpc push-sweep --plant humanoid --force-max 480 --force-tol 30 --grid-points 2 \
    --baselines strongest --set \
    '{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}, whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 10000, disturbance_momentum: 0.04}}}' \
    --out "$out/fig4_humanoid_angular_momentum_measured_guard5_disturbance" $sweep_args
# The default and the three options of the hand and the controller (the measured force in
# the QP's dynamics, the guard at 5 m/s^2, the angular momentum task; their hand cases
# only) at the five gait phases between the protocol's.
drake-handmpc push-sweep --plant humanoid --force-max 480 --force-tol 30 --grid-points 2 \
    --phases 0.1 0.3 0.5 0.7 0.9 --out "$out/fig4_humanoid_default_phases_between" $sweep_args
hand_sweep humanoid angular_momentum_measured_guard5_phases_between \
    --phases 0.1 0.3 0.5 0.7 0.9 --set \
    '{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}, whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 10000}}}'
hand_sweep humanoid angular_momentum_measured_guard5_axis_phases_between \
    --phases 0.1 0.3 0.5 0.7 0.9 --set \
    '{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}, whole_body: {feedback_force_in_dynamics: measured, angular_momentum: {enabled: true, weight: 10000}, hand_axis: {enabled: true}}}'
