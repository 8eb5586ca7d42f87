#!/usr/bin/env bash
# Reproduces the paper's results, one command each, into out/paper/. Long: the full
# qp-compare sweep takes minutes, the humanoid push-sweep hours on 2 cores (every sweep
# resumes if interrupted: run this script again). Pass extra sweep flags through SWEEP_ARGS,
# e.g. SWEEP_ARGS="--executor ray --ray-address ray://head:10001".
set -euo pipefail
out=${OUT:-out/paper}
sweep_args=${SWEEP_ARGS:-}

drake-handmpc bench-miqp --out "$out/table1_miqp"               # Table I
drake-handmpc qp-compare --out "$out/qp1_vs_qp2" $sweep_args     # Sec. V-B, 2,000,000 cases
drake-handmpc bench-mpc --out "$out/bench_mpc"                   # Stage-1 solve times
drake-handmpc demo --out "$out/fig5_demo"                        # Fig. 5, with the hand
drake-handmpc demo --no-hand --out "$out/fig5_demo_no_hand" || true   # the same push falls
drake-handmpc push-sweep --plant lipm --out "$out/fig4_lipm" $sweep_args
drake-handmpc push-sweep --plant humanoid --out "$out/fig4_humanoid" $sweep_args   # Fig. 4
