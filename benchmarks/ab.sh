#!/usr/bin/env bash
# tsph against an earlier revision of itself, on this machine, in one sitting. This host's speed
# moves by tens of per cent from day to day (the same binary's bench figures), so a speed-up is
# only measured against a baseline timed beside it: this builds BASE in a git worktree, then runs
# `tsph bench` with the two binaries in turn, ROUNDS times, so that slow and fast spells fall on
# both. The results must be the same bits (the changes it is for are speed-only); the bench
# does not check that, tests/tgv.rs and the commit's own runs do.
#
#   benchmarks/ab.sh 494706b                       # -> docs/results/bench/ab/
#   ROUNDS=3 REPEAT=3 OUT=/tmp/ab benchmarks/ab.sh HEAD~3
#
# Output: $OUT/{base,new}-R.json (`tsph bench --json`, round R) and $OUT/ab.json, $OUT/ab.md:
# per case and thread count, each binary's median particle-steps/s over the rounds, the ratio,
# and the median ns per listed pair of each pass.
set -euo pipefail
cd "$(dirname "$0")/.."
BASE=${1:?usage: benchmarks/ab.sh BASE_REV}
OUT=${OUT:-docs/results/bench/ab}
ROUNDS=${ROUNDS:-3}
REPEAT=${REPEAT:-3}
T=${TSPH_BIN:-./target/release/tsph}
WT=${WT:-target/ab-worktree}
rev=$(git rev-parse --short=12 "$BASE")
if [ ! -x "$WT/target/release/tsph" ] || [ "$(git -C "$WT" rev-parse --short=12 HEAD)" != "$rev" ]; then
  git worktree remove --force "$WT" 2>/dev/null || rm -rf "$WT"
  git worktree prune
  git worktree add --detach "$WT" "$rev"
  (cd "$WT" && cargo build --release -p tsph)
fi
[ -x "$T" ] || cargo build --release -p tsph
mkdir -p "$OUT"
rm -f "$OUT"/base-*.json "$OUT"/new-*.json
for r in $(seq "$ROUNDS"); do
  "$WT/target/release/tsph" bench --repeat "$REPEAT" --json "$OUT/base-$r.json" > /dev/null
  "$T" bench --repeat "$REPEAT" --json "$OUT/new-$r.json" > /dev/null
done
python3 benchmarks/ab.py "$OUT"
