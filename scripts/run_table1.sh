#!/usr/bin/env bash
# Table I with the shipped checkpoints and the oracle demos: every column, for the methods and
# pose kinds named, TRIALS trials each, 2 worker processes. Resumable: rerun with the same
# settings (or a larger TRIALS) and only the missing trials run. The raw per-trial records stay
# under runs/table1 (git-ignored); the tables, plots and summaries are copied to docs/table1/.
#
#   scripts/run_table1.sh                                   # 50 trials, all methods, both poses
#   TRIALS=10 METHODS="lndf geom" POSES=upright scripts/run_table1.sh
set -euo pipefail
cd "$(dirname "$0")/.."
LNDF=${LNDF:-.venv/bin/lndf}
OUT=${OUT:-runs/table1}
TRIALS=${TRIALS:-50}
read -r -a methods <<<"${METHODS:-lndf geom ndf}"
read -r -a poses <<<"${POSES:-upright arbitrary}"
for pose in "${poses[@]}"; do
  for method in "${methods[@]}"; do
    "$LNDF" eval --suite table1 --methods "$method" --poses "$pose" --trials "$TRIALS" --workers "${WORKERS:-2}" --out "$OUT"
  done
done
# The report counts every finished trial (up to the paper's 200), whatever TRIALS this call used.
"$LNDF" eval --suite table1 --report-only --trials 200 --out "$OUT"
mkdir -p docs/table1
cp "$OUT"/table1.md "$OUT"/table1.json "$OUT"/table1_*.png docs/table1/
