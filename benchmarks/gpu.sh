#!/usr/bin/env bash
# DreamerfD `paper` preset updates/s on a GPU, in well under 5 minutes.
# Target: >= 20 updates/s on one H100 (the paper's 280k updates in about 4 hours).
# Needs a CUDA build of torch and the project installed (pip install -e .).
set -euo pipefail
cd "$(dirname "$0")/.."
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || true
timeout 280 python benchmarks/dreamer_speed.py --presets paper small --device cuda --updates 200
