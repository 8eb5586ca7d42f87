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
drake-handmpc push-sweep --plant lipm --out "$out/fig4_lipm" $sweep_args
drake-handmpc push-sweep --plant humanoid --force-max 640 --force-tol 10 \
    --out "$out/fig4_humanoid" $sweep_args                      # Fig. 4
