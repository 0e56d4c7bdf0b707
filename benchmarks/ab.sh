#!/usr/bin/env bash
# tsph against an earlier revision of itself, on this machine, in one sitting. This host's speed
# moves by tens of per cent from day to day (the same binary's bench figures), so a speed-up is
# only measured against a baseline timed beside it: this builds BASE in a git worktree, then runs
# `tsph bench` with the two binaries in turn, ROUNDS times, so that slow and fast spells fall on
# both. The results must be the same bits (the changes it is for are speed-only): SAME_BITS
# checks that on the cases it names before any timing.
#
#   benchmarks/ab.sh 494706b                       # -> docs/results/bench/ab/
#   ROUNDS=3 REPEAT=3 OUT=/tmp/ab benchmarks/ab.sh HEAD~3
#   NEW_RUSTFLAGS="-C target-cpu=x86-64-v3" OUT=docs/results/bench/ab-v3 benchmarks/ab.sh HEAD
#                                                  # one revision, two builds: the flags' gain
#
# BASE_BIN=path uses that binary as the base instead of building BASE (BASE then only names it);
# NEW_RUSTFLAGS builds the new binary with those flags in target/ab-new. SAME_BITS="CASE[:k=v,...] ..."
# runs each case with both binaries first and stops unless their energy.csv are the same bytes
# (the list goes to $OUT/same_bits.txt).
#
# Output: $OUT/{base,new}-R.json (`tsph bench --json`, round R) and $OUT/ab.json, $OUT/ab.md:
# per case and thread count, each binary's median particle-steps/s over the rounds, the ratios
# (of the medians, of the best rounds, round by round) and the median ns per listed pair of
# each pass (benchmarks/ab.py, which can also tabulate an OUT again on its own).
set -euo pipefail
cd "$(dirname "$0")/.."
BASE=${1:?usage: benchmarks/ab.sh BASE_REV}
OUT=${OUT:-docs/results/bench/ab}
ROUNDS=${ROUNDS:-3}
REPEAT=${REPEAT:-3}
T=${TSPH_BIN:-./target/release/tsph}
WT=${WT:-target/ab-worktree}
rev=$(git rev-parse --short=12 "$BASE")
TB=${BASE_BIN:-$WT/target/release/tsph}
if [ -z "${BASE_BIN:-}" ] && { [ ! -x "$TB" ] || [ "$(git -C "$WT" rev-parse --short=12 HEAD)" != "$rev" ]; }; then
  git worktree remove --force "$WT" 2>/dev/null || rm -rf "$WT"
  git worktree prune
  git worktree add --detach "$WT" "$rev"
  (cd "$WT" && cargo build --release -p tsph)
fi
export AB_NEW_RUSTFLAGS=${NEW_RUSTFLAGS:-}
if [ -n "$AB_NEW_RUSTFLAGS" ]; then
  RUSTFLAGS="$AB_NEW_RUSTFLAGS" CARGO_TARGET_DIR=${NEW_TARGET:-target/ab-new} cargo build --release -p tsph
  T=${NEW_TARGET:-target/ab-new}/release/tsph
fi
[ -x "$T" ] || cargo build --release -p tsph
mkdir -p "$OUT"
rm -f "$OUT"/base-*.json "$OUT"/new-*.json "$OUT"/same_bits.txt
for spec in ${SAME_BITS:-}; do
  case_file=${spec%%:*}; sets=()
  if [ "$spec" != "$case_file" ]; then
    IFS=, read -ra kvs <<< "${spec#*:}"
    for kv in "${kvs[@]}"; do sets+=(--set "$kv"); done
  fi
  for which in base new; do
    bin=$TB; [ $which = new ] && bin=$T
    "$bin" run "$case_file" "${sets[@]}" --set output.snapshots=false --quiet --force \
      --out "target/ab-bits/$which" > /dev/null
  done
  cmp target/ab-bits/base/energy.csv target/ab-bits/new/energy.csv
  echo "$spec: energy.csv the same bytes" >> "$OUT/same_bits.txt"
done
for r in $(seq "$ROUNDS"); do
  "$TB" bench --repeat "$REPEAT" --json "$OUT/base-$r.json" > /dev/null
  "$T" bench --repeat "$REPEAT" --json "$OUT/new-$r.json" > /dev/null
done
python3 benchmarks/ab.py "$OUT"
