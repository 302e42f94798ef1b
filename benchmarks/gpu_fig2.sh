#!/usr/bin/env bash
# Figure 2 at the paper's scale on one GPU: Heat Invader k = 25, 50, 100, 200, the three
# algorithms, 50 seeds each (12 populations of 50 = 600 runs, 200 episodes), then the figure.
#   bash benchmarks/gpu_fig2.sh             # writes $OUT/fig2_gpu (default OUT=sweeps)
# Expected device time (a projection from kernel counts, not yet measured): 5-10 minutes on
# one H100 with 4 populations at a time (~10 GB of replay each); rerunning the same command
# resumes an interrupted sweep. pdrl.analysis.plot then reads the sweep like any other.
set -euo pipefail
OUT="${OUT:-sweeps}"
JOBS="${JOBS:-4}"
PY="${PY:-.venv/bin/python}"
test -x "$PY" || PY=python
export WANDB_MODE=disabled
start=$(date +%s)
"$PY" -m pdrl.run -m +experiment=fig2 device=cuda logger=none train.eval_frames=false \
    hydra.launcher.n_jobs="$JOBS" hydra.sweep.dir="$OUT/fig2_gpu"
echo "fig2 wall time: $(( $(date +%s) - start )) s" | tee "$OUT/fig2_gpu/wall_time.txt"
"$PY" -m pdrl.analysis.plot "$OUT/fig2_gpu"
