#!/usr/bin/env bash
# Reproduce the shipped default checkpoints: train L-NDF and NDF with the `cpu` config (fixed
# step counts and seeds, so the weights are the same on any CPU machine), then evaluate them and
# write lndf/assets/checkpoints/{lndf,ndf}_default.{pt,json}.
#
#   scripts/train_default.sh            # both networks, side by side, one thread each
#   LNDF_STEPS=N NDF_STEPS=M scripts/train_default.sh   # end at the shipped steps (see the .json)
#   MAX_MINUTES=58 scripts/train_default.sh             # also stop each run after 58 minutes
#   MODELS=lndf THREADS=2 LNDF_STEPS=N scripts/train_default.sh   # one network on both cores
#
# Interrupted? Run it again: each run resumes from its last checkpoint and ends where an
# uninterrupted run would have. Logs: runs/default_{lndf,ndf}.log; curves in runs/default_*/loss.png.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
LNDF=${LNDF:-.venv/bin/lndf}
OUT=${OUT:-runs}
mkdir -p "$OUT"

train() {  # train KIND [STEPS]
  local kind=$1 steps=${2:-} dir="$OUT/default_$1" args=()
  [[ -f "$dir/checkpoints/last.pt" ]] && args+=(--resume)
  [[ -n "$steps" ]] && args+=(--steps "$steps")
  [[ -n "${MAX_MINUTES:-}" ]] && args+=(--max-minutes "$MAX_MINUTES")
  nice -n 10 "$LNDF" train "cpu-$kind" --out "$dir" \
    --data-root "$OUT/data" --threads "${THREADS:-1}" "${args[@]}" >>"$OUT/default_$kind.log" 2>&1
}

read -r -a models <<<"${MODELS:-lndf ndf}"
for kind in "${models[@]}"; do
  steps_var="${kind^^}_STEPS"
  train "$kind" "${!steps_var:-}" &
done
wait
for kind in "${models[@]}"; do
  "$PY" scripts/ship_checkpoint.py "$OUT/default_$kind"
done
