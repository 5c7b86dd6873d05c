#!/usr/bin/env bash
# Table I with the shipped checkpoints and the oracle demos: every column, for the methods and
# pose kinds named, TRIALS trials each, through one pool of WORKERS (2) processes. Trials go out
# round-robin over the columns, so stopping at any time (Ctrl-C, or kill the `lndf eval suite`
# process) leaves every column grown evenly; rerun with the same settings (or a larger TRIALS)
# and only the missing trials run. The working folder is runs/table1 (git-ignored). On exit,
# finished or stopped, the tables, plots and summaries are copied to docs/table1/, and every
# column's trial records (trials.jsonl and the config.json that guards its settings) to
# docs/table1/records/, so a fresh clone resumes where the committed results stopped.
#
#   scripts/run_table1.sh                                   # 50 trials, all methods, both poses
#   TRIALS=10 METHODS="lndf geom" POSES=upright scripts/run_table1.sh
set -euo pipefail
cd "$(dirname "$0")/.."
LNDF=${LNDF:-.venv/bin/lndf}
OUT=${OUT:-runs/table1}
RECORDS=${RECORDS:-docs/table1/records}
TRIALS=${TRIALS:-50}
read -r -a methods <<<"${METHODS:-elndf lndf geom ndf}"
read -r -a poses <<<"${POSES:-upright arbitrary}"

# Copy each column's records from $1 to $2 where $2 has fewer finished trials (or none).
sync_records() {
  local from=$1 to=$2 f
  [ -d "$from" ] || return 0
  while IFS= read -r f; do
    [ -s "$from/$f" ] || continue
    if [ ! -e "$to/$f" ] || [ "$(wc -l <"$from/$f")" -gt "$(wc -l <"$to/$f")" ]; then
      mkdir -p "$to/$(dirname "$f")"
      cp "$from/$(dirname "$f")/config.json" "$from/$f" "$to/$(dirname "$f")/"
    fi
  done < <(cd "$from" && find . -name trials.jsonl -path './*/*/*/trials.jsonl' | sort)
}

# The report counts every finished trial (up to the paper's 200), whatever TRIALS this call used.
report() {
  "$LNDF" eval suite --report-only --trials 200 --out "$OUT" || return 0
  mkdir -p docs/table1
  cp "$OUT"/table1.md "$OUT"/table1.json "$OUT"/table1_*.png docs/table1/
  sync_records "$OUT" "$RECORDS"
}

sync_records "$RECORDS" "$OUT"
trap report EXIT
"$LNDF" eval suite --methods "${methods[@]}" --poses "${poses[@]}" --trials "$TRIALS" \
  --workers "${WORKERS:-2}" --out "$OUT"
