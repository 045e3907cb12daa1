#!/usr/bin/env bash
# DreamerfD `paper` (the authors' update and schedule) on one GPU: its train calls/s first,
# then as much of `paper-early` (seed 0) as fits in the time left. The run keeps a checkpoint
# at every mark (2k steps: 4,000 calls), so rerunning this script resumes it.
#   BUDGET=540 OUT=runs bash benchmarks/gpu.sh
# Needs a CUDA build of torch and the project installed (pip install -e .).
set -euo pipefail
cd "$(dirname "$0")/.."
BUDGET=${BUDGET:-540}
OUT=${OUT:-runs}
start=$(date +%s)
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || true
timeout 120 python benchmarks/dreamer_speed.py --presets paper --device cuda --updates 50
left=$((BUDGET - ($(date +%s) - start)))
echo "paper-early for ${left} s (12,000 calls in all; at the rate above: the marks that fit)"
timeout --signal=INT "${left}" python -m needlebench.cli run --agent dreamerfd --preset paper \
  --protocol paper-early --seed 0 --device cuda --out "${OUT}" || true
ls "${OUT}"/*.json 2>/dev/null || echo "no results file yet: rerun to resume from the last mark"
