#!/usr/bin/env bash
# PySPH 1.0b2 beside tsph on the same 2D Taylor–Green vortex, on this machine, with the same
# threads: Re 100, box [0,1]², 50² particles, c0 = 10, quintic spline, h = Δx, t_end = 2, a 10 %
# random start perturbation (tsph's cases/tgv2d.toml; PySPH's `taylor_green` example with
# `--nx 50 --re 100 --tf 2 --perturb 0.1`). Prints and writes both throughputs
# (particle-steps/s), both errors against the exact decay and their ratio, with the machine:
#
#   benchmarks/pysph/run.sh            # PySPH installed into benchmarks/pysph/.venv (~4 min once)
#   SCHEMES="wcsph edac tvf" THREADS=2 REPEAT=3 OUT=docs/results/peer benchmarks/pysph/run.sh
#
# Output: $OUT/peer.json (every figure) and $OUT/peer.md (the table the README quotes).
set -euo pipefail
cd "$(dirname "$0")/../.."
HERE=benchmarks/pysph
VENV=${VENV:-$HERE/.venv}
OUT=${OUT:-docs/results/peer}
THREADS=${THREADS:-2}
SCHEMES=${SCHEMES:-wcsph edac tvf}
REPEAT=${REPEAT:-3}
T=${TSPH_BIN:-./target/release/tsph}
mkdir -p "$OUT"
if [ ! -x "$VENV/bin/pysph" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet pysph==1.0b2 matplotlib
fi
[ -x "$T" ] || cargo build --release --workspace
omp=()
[ "$THREADS" -gt 1 ] && omp=(--openmp)
# REPEAT rounds, each running every PySPH scheme and then tsph, so that a slow spell of this
# shared host falls on both codes; compare.py reports each code's median and range.
rm -f "$OUT"/*.times
for r in $(seq "$REPEAT"); do
  for s in $SCHEMES; do
    rm -rf "$OUT/pysph-$s"
    t0=$(date +%s.%N)
    OMP_NUM_THREADS=$THREADS "$VENV/bin/pysph" run taylor_green --scheme "$s" --nx 50 --re 100 \
      --tf 2.0 --perturb 0.1 "${omp[@]}" -d "$OUT/pysph-$s" > "$OUT/pysph-$s.log" 2>&1
    t1=$(date +%s.%N)
    echo "$t0 $t1" > "$OUT/pysph-$s.wall"
    "$VENV/bin/python" "$HERE/compare.py" --seconds "$OUT/pysph-$s" >> "$OUT/pysph-$s.times"
  done
  RAYON_NUM_THREADS=$THREADS "$T" run cases/tgv2d.toml --set output.snapshots=false \
    --out "$OUT/tsph" --force --quiet
  "$VENV/bin/python" "$HERE/compare.py" --seconds "$OUT/tsph" >> "$OUT/tsph.times"
done
"$VENV/bin/python" "$HERE/compare.py" "$OUT" $SCHEMES
# Keep the energy history (results.npz), the .info and the log, not the particle dumps and
# PySPH's own plots (tens of MB per scheme).
for s in $SCHEMES; do
  find "$OUT/pysph-$s" \( -name 'taylor_green_*.npz' -o -name '*.hdf5' -o -name '*.png' -o -name 'mayavi_config.py' \) -delete
done
rm -f "$OUT"/tsph/checkpoint.tsph
