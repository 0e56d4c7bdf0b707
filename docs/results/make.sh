#!/usr/bin/env bash
# Regenerates every file under docs/results/ from the shipped cases, and the README's results
# block from them. Nothing in docs/results/ is written by hand except README.md.
#
#   docs/results/make.sh                   # everything (more than a day on the project's 2-core
#                                          # machine: the 64³ and 256² steps take hours each)
#   SKIP_3D=1 docs/results/make.sh         # without the 3D steps (the 2D ones still take hours)
#   ONLY=bench docs/results/make.sh        # one step (tgv2d, tgv2d-8x8, resolution, shifting,
#                                          # extremes, tgv3d-re100, tgv3d, tgv3d-64, tgv3d-cfl, tgv3d-cfl-small, tgv3d-64-cfl, les, les-200, les-sigma-3d, re400-64, re3000, les-8x8-128, les-8x8-256, les-dt-8x8, les-viscosity, les-viscosity-3d, msph-start, start-glass, les-re100, msph-start-2d,
#                                          # walls, channel, channel-rest, channel3d, wall-trials, channel-glm, lagrangian, lagrangian-3d, geometry, geometry-2d-lanes, kernels, bench, bench-closures, bench-geometry, bench-indices, bench-lanes8, bench-ab, bench-ab-fc66efc, bench-ab-f5a2028, bench-turns-b5a641e, bench-turns-194c499, bench-turns-9a0f18a, bench-pair-window, bench-scaling-delta_les, bench-scaling-delta_les-indices, bench-turns-18c3cce, bench-turns-64ab617, bench-turns-c3bc9ef, bench-plain-layouts, tgv3d-215, bench-ab-v3, peer), then the README block
#
# Each step prints its wall time; the machine description is in bench/bench.json.
set -euo pipefail
cd "$(dirname "$0")/../.."
R=docs/results
# TSPH_BIN: an already built tsph (its plugins beside it), e.g. to regenerate from a worktree.
if [ -z "${TSPH_BIN:-}" ]; then
  cargo build --release --workspace
fi
T=${TSPH_BIN:-./target/release/tsph}
want() { [ -z "${ONLY:-}" ] || [ "$ONLY" = "$1" ]; }
step() { local name=$1; shift; want "$name" || return 0; local t0=$SECONDS; echo "== $name: $*" >&2; "$@"; echo "== $name: $((SECONDS - t0)) s" >&2; }
fresh() { want "$1" || return 0; rm -rf "$R/$1"; mkdir -p "$R/$1"; }
ALL="--closure none --closure eddy_viscosity --closure glm --closure msph"
NOSNAP="--set output.snapshots=false"

fresh tgv2d
step tgv2d $T compare cases/tgv2d.toml $ALL --closure sph_epsilon --closure sph_alpha $NOSNAP --out $R/tgv2d --force
fresh tgv2d-8x8
step tgv2d-8x8 $T compare cases/tgv2d-8x8.toml $ALL $NOSNAP --out $R/tgv2d-8x8 --force
fresh resolution
step resolution $T sweep cases/tgv2d.toml --set resolution=25,50,100 $NOSNAP --out $R/resolution --force
fresh shifting
step shifting $T sweep cases/tgv2d.toml --set sph.shifting=0,0.25,0.5,1.0 --set resolution=50,100 $NOSNAP --out $R/shifting --force
fresh extremes
step extremes $T sweep cases/extremes.toml --out $R/extremes --force
fresh tgv3d-re100
step tgv3d-re100 $T sweep cases/tgv3d-re100.toml --set resolution=16,24 --out $R/tgv3d-re100 --force
if [ -z "${SKIP_3D:-}" ]; then
  fresh tgv3d
  step tgv3d $T compare cases/tgv3d.toml $ALL $NOSNAP --out $R/tgv3d --force
fi
# The 3D default case at 64³, the review's resolution, to t = 10 (issue 13: the measured wall
# time of the run its 15-minute aim is about; 30–40 min here), against the 512³ DNS.
if [ -z "${SKIP_3D:-}" ]; then
  fresh tgv3d-64
  step tgv3d-64 $T compare cases/tgv3d.toml --set resolution=64 --closure none $NOSNAP --set checkpoint.every_minutes=10 --out $R/tgv3d-64 --force
fi
# What the time step costs in accuracy (issue 13: a speed/accuracy trade, the run's steps ∝ 1/C_cfl):
# the 3D default case at 32³ to t = 10 with C_cfl from PHYSICS.md §1.7's 0.25 to past the
# leapfrog's acoustic limit (about 6 min).
if [ -z "${SKIP_3D:-}" ]; then
  fresh tgv3d-cfl
  step tgv3d-cfl $T sweep cases/tgv3d.toml --set time.cfl=0.25,0.3,0.35,0.4,0.5,0.6 $NOSNAP --out $R/tgv3d-cfl --force
  # … and the closures of the 32³ table at C_cfl 0.5, against tgv3d/compare.csv's at 0.25.
  step tgv3d-cfl $T compare cases/tgv3d.toml --set time.cfl=0.5 $ALL $NOSNAP --out $R/tgv3d-cfl/closures --force
fi
# Whether C_cfl 0.25 is itself converged in the step: the 32³ table's closures at half of it
# (about 20 min).
if [ -z "${SKIP_3D:-}" ]; then
  fresh tgv3d-cfl-small
  step tgv3d-cfl-small $T compare cases/tgv3d.toml --set time.cfl=0.125 $ALL $NOSNAP --out $R/tgv3d-cfl-small --force
fi
# The same trade at 64³, the review's resolution: C_cfl 0.5, the largest the 32³ sweep held within
# 1 % of 0.25's ε(t) L2 error, to t = 10 against tgv3d-64's run at 0.25 (about 12 min).
if [ -z "${SKIP_3D:-}" ]; then
  fresh tgv3d-64-cfl
  step tgv3d-64-cfl $T run cases/tgv3d.toml --set resolution=64 --set time.cfl=0.5 $NOSNAP --out $R/tgv3d-64-cfl --force --quiet
  want tgv3d-64-cfl && rm -f $R/tgv3d-64-cfl/checkpoint.tsph
fi
# LES closures (issue 11): the high-Re single-mode vortex, the 8×8 field, 3D Re 400 at 32³.
LES="--closure none --closure sps --closure sps:model=wale --closure sps:model=sigma --closure delta_les --closure msph"
fresh les
step les $T compare cases/tgv2d-re1e4.toml $LES --closure eddy_viscosity --closure glm $NOSNAP --out $R/les/tgv2d-re1e4 --force
step les $T compare cases/tgv2d-re1e5.toml $LES --closure eddy_viscosity --closure glm $NOSNAP --out $R/les/tgv2d-re1e5 --force
step les $T compare cases/tgv2d-8x8.toml --closure none --closure msph --closure sps --closure delta_les $NOSNAP --out $R/les/tgv2d-8x8 --force
if [ -z "${SKIP_3D:-}" ]; then
  # σ is left out in 3D for time (each 32³ run takes 5–15 min here).
  step les $T compare cases/tgv3d-re400.toml --closure none --closure sps --closure sps:model=wale --closure delta_les --closure msph $NOSNAP --out $R/les/tgv3d-re400 --force
fi
# The single-mode vortex at Re 10⁵ at 200² (issue 11): does δ-LES-SPH's gain at 100² hold when
# the resolution doubles? (about 15 min here for the two runs)
fresh les-200
step les-200 $T compare cases/tgv2d-re1e5.toml --set resolution=200 --closure none --closure delta_les $NOSNAP --out $R/les-200 --force
# … and the other closures of the 100² table at 200² (about an hour here for the six).
step les-200 $T compare cases/tgv2d-re1e5.toml --set resolution=200 --closure sps --closure sps:model=wale --closure sps:model=sigma --closure msph --closure eddy_viscosity --closure glm $NOSNAP --out $R/les-200/others --force
# … and at Re 10⁴ for the default scheme and δ-LES-SPH (about 30 min here).
step les-200 $T compare cases/tgv2d-re1e4.toml --set resolution=200 --closure none --closure delta_les $NOSNAP --out $R/les-200/re1e4 --force
# … and mSPH and WALE at Re 10⁴ (about 25 min here).
step les-200 $T compare cases/tgv2d-re1e4.toml --set resolution=200 --closure msph --closure sps:model=wale $NOSNAP --out $R/les-200/re1e4-others --force
# … and the rest of the 100² table's closures at Re 10⁴ (about an hour here for the four).
step les-200 $T compare cases/tgv2d-re1e4.toml --set resolution=200 --closure sps --closure sps:model=sigma --closure eddy_viscosity --closure glm $NOSNAP --out $R/les-200/re1e4-rest --force
# The σ model in 3D (issue 11), its own step for time (about 15 min at 32³ here); σ vanishes
# in every 2D flow, so 3D is the only place it acts.
if [ -z "${SKIP_3D:-}" ]; then
  fresh les-sigma-3d
  step les-sigma-3d $T compare cases/tgv3d-re400.toml --closure sps:model=sigma $NOSNAP --out $R/les-sigma-3d --force
fi
# 3D Re 400 at 64³, the review's resolution (issues 11, 13, 14): the default scheme (about
# 50 min alone on the 2-core machine; each closure 1.4–4× that) and msph from a glass.
if [ -z "${SKIP_3D:-}" ]; then
  fresh re400-64
  step re400-64 $T compare cases/tgv3d-re400.toml --set resolution=64 --closure none $NOSNAP --out $R/re400-64/none --force
  # msph from the glass start (issue 14), longer than the default scheme. The committed run was
  # stopped with SIGINT at t = 8.22 for time and completed from its checkpoint (`tsph run
  # --restart docs/results/re400-64/msph-glass/msph --out …`, its folder copied back; the
  # summary's restarted_from says so and its wall time is the restart's).
  step re400-64 $T compare cases/tgv3d-re400.toml --set resolution=64 --closure msph --set flow.perturbation=0.45 --set flow.relax=300 $NOSNAP --out $R/re400-64/msph-glass --force
  # Plain WCSPH (no δ-SPH, no shifting; issue 14, the review's Figure 2.5 third curve).
  step re400-64 $T compare cases/tgv3d-re400.toml --set resolution=64 --closure none --set sph.delta_sph=0 --set sph.shifting=0 $NOSNAP --out $R/re400-64/plain --force
  # SPS (Smagorinsky, the default parameters; issue 11). The committed run's process was killed
  # at t = 3.6 (a session's end, no summary written) and completed from its checkpoint (`tsph run
  # --restart <run>/sps --out …`, its folder copied here and tabulated with `tsph collect`; the
  # summary's restarted_from says so and its wall time is the restart's).
  step re400-64 $T compare cases/tgv3d-re400.toml --set resolution=64 --closure sps --set checkpoint.every_minutes=10 $NOSNAP --out $R/re400-64/sps --force
  # The review's Figure 2.5 as tsph draws it: the three runs' ε(t) with the reference, one plot.
  step re400-64 $T collect "$R/re400-64/plain/none=plain WCSPH" "$R/re400-64/none/none=δ-SPH + shifting (default)" "$R/re400-64/msph-glass/msph=msph (glass start)" --out $R/re400-64/figure-2.5 --force
fi
# The review's Figure 2.6, Re 3000 (issue 14), for the record: no reference exists, so the
# runs report no ε(t) error. At 32³: the default scheme, msph from a glass, plain WCSPH.
if [ -z "${SKIP_3D:-}" ]; then
  fresh re3000
  step re3000 $T compare cases/tgv3d-re3000.toml --closure none --closure msph --set flow.perturbation=0.45 --set flow.relax=300 $NOSNAP --out $R/re3000/glass --force
  step re3000 $T compare cases/tgv3d-re3000.toml --closure none --set sph.delta_sph=0 --set sph.shifting=0 $NOSNAP --out $R/re3000/plain --force
fi
# The 8×8 field at 128² for msph (about 15 min on the 2-core machine; 256² would take 2–5 h
# per closure).
fresh les-8x8-128
step les-8x8-128 $T compare cases/tgv2d-8x8.toml --set resolution=128 --closure msph $NOSNAP --out $R/les-8x8-128 --force
# … and SPS and δ-LES-SPH at 128² (about an hour here for the two).
step les-8x8-128 $T compare cases/tgv2d-8x8.toml --set resolution=128 --closure sps --closure delta_les $NOSNAP --out $R/les-8x8-128/rest --force
# … and no closure at 128² (about 15 min here).
step les-8x8-128 $T compare cases/tgv2d-8x8.toml --set resolution=128 --closure none $NOSNAP --out $R/les-8x8-128/none --force
# The 8×8 field at 256² for msph (issue 11; about 2.2 h here). The committed run was stopped
# with SIGINT at t = 8.64 for a session's end and completed from its checkpoint (`tsph run
# --restart <run>/msph --out …`); its first part's summary is kept as summary-interrupted.json
# and the table written with `tsph collect` (the msph-glass precedent above).
fresh les-8x8-256
step les-8x8-256 $T compare cases/tgv2d-8x8.toml --set resolution=256 --closure msph --set checkpoint.every_minutes=10 $NOSNAP --out $R/les-8x8-256 --force
# Every 8×8 run of the LES table refitted over the 64² runs' band, k = 7–16 (tsph fits k up to
# N/4, so the runs' own slopes cover different bands): the table's common-band column.
RUNS8=""
for r in les/tgv2d-8x8/none les/tgv2d-8x8/msph les/tgv2d-8x8/sps les/tgv2d-8x8/delta_les les-8x8-128/none/none \
         les-8x8-128/rest/sps les-8x8-128/rest/delta_les les-8x8-128/msph les-8x8-256/msph; do RUNS8="$RUNS8 $R/$r=$r"; done
step les-8x8-256 $T slope $RUNS8 --k 7-16 --out $R/les-8x8-256/slopes-k7-16.csv
# δ-LES-SPH's own time-step bound dt ≤ C h²/ν_δ (ν_δ = 2500 ν_t sets its step): C against the
# stability limit of the host's density update, ≈ 0.26 for the quintic at h = Δx (tests/les.rs);
# about 40 min.
fresh les-dt-8x8
step les-dt-8x8 $T compare cases/tgv2d-8x8.toml --closure delta_les:dt_diffusion=0.0625 --closure delta_les --closure delta_les:dt_diffusion=0.18 --closure delta_les:dt_diffusion=0.25 --closure delta_les:dt_diffusion=0.5 --closure delta_les:dt_diffusion=0 $NOSNAP --out $R/les-dt-8x8 --force
# δ-LES-SPH's viscous operator: the paper's MCG form (default) against Morris's (viscosity=morris)
# where viscosity sets the flow: laminar start-up Poiseuille and Couette between walls and the
# 2D Taylor–Green vortex at Re 100, and at Re 10⁴ where both should agree (about 3 min). The steady Poiseuille run relaxes the
# energy-growth guard: the MCG run's energy passes 1.25× the exact one at t = 0.36 and the guard
# would stop it there; relaxed, it shows where that run settles.
fresh les-viscosity
les_viscosity() {
  local v="--closure none --closure delta_les --closure delta_les:viscosity=morris"
  $T compare cases/poiseuille2d.toml $v --set t_end=0.25 $NOSNAP --out $R/les-viscosity/poiseuille2d --force
  $T compare cases/poiseuille2d.toml $v --set t_end=1 --set time.energy_growth_limit=100 $NOSNAP --out $R/les-viscosity/poiseuille2d-steady --force
  $T compare cases/poiseuille2d.toml --closure none --set 'sph.viscosity="monaghan_cleary"' --set t_end=0.25 --set time.energy_growth_limit=100 $NOSNAP --out $R/les-viscosity/poiseuille2d-host-mcg --force
  # Which of δ-LES-SPH's parts makes its MCG run better than the host's MCG: the bare
  # operator (no ν_t, ν_δ, shifting, tensile control), then each part back on.
  local bare="c_s=0,c_delta=0,shifting=0,tensile_control=false"
  $T compare cases/poiseuille2d.toml --closure delta_les:$bare --closure delta_les:$bare,viscosity=morris \
    --closure delta_les:c_delta=0,shifting=0,tensile_control=false --closure delta_les:c_s=0,shifting=0,tensile_control=false \
    --closure delta_les:c_s=0,c_delta=0 --set t_end=0.25 --set time.energy_growth_limit=100 $NOSNAP \
    --out $R/les-viscosity/poiseuille2d-parts --force
  # The viscous step each operator needs: the host's bound is C_ν h²/(κν), κ = 1 for Morris's
  # form and 3 for MCG's, so sweeping C_ν spans both forms' stability limits (C_ν/κ).
  $T sweep cases/poiseuille2d.toml --closure none --set sph.viscosity=morris,monaghan_cleary \
    --set time.viscous=0.0625,0.125,0.1875,0.25,0.27,0.3,0.33,0.375 --set t_end=0.25 \
    --set time.energy_growth_limit=100 $NOSNAP --out $R/les-viscosity/poiseuille2d-dt --force
  $T compare cases/couette2d.toml $v --set t_end=0.25 $NOSNAP --out $R/les-viscosity/couette2d --force
  $T compare cases/tgv2d.toml $v $NOSNAP --out $R/les-viscosity/tgv2d --force
  $T compare cases/tgv2d-re1e4.toml --closure delta_les --closure delta_les:viscosity=morris $NOSNAP --out $R/les-viscosity/tgv2d-re1e4 --force
}
step les-viscosity les_viscosity
# … and in 3D at Re 400, 32³, where ν still matters (the MCG run is les/tgv3d-re400's
# delta_les; about 30 min here).
if [ -z "${SKIP_3D:-}" ]; then
  fresh les-viscosity-3d
  step les-viscosity-3d $T compare cases/tgv3d-re400.toml --closure delta_les:viscosity=morris $NOSNAP --out $R/les-viscosity-3d --force
fi
# Issue 14: msph's start on 3D TGV Re 400 at 32³, masses from the kernel sums (default) and uniform (the old start).
fresh msph-start
step msph-start $T sweep cases/tgv3d-re400.toml --closure msph --set sph.summation_mass=kernel_sum,uniform $NOSNAP --out $R/msph-start --force
# Issue 14: a glass start (perturbation 0.45 Δx, then 300 relaxation sweeps, `flow.relax`) for
# the default scheme and msph on 3D TGV Re 400 at 32³; the lattice starts are in les/tgv3d-re400.
fresh start-glass
step start-glass $T compare cases/tgv3d-re400.toml --closure none --closure msph --set flow.perturbation=0.45 --set flow.relax=300 $NOSNAP --out $R/start-glass --force
# … and which of the two does it, at 24³ to t = 1.5 (msph, as the test a_glass_start_removes_the_lattice_burst).
step start-glass $T sweep cases/tgv3d-re400.toml --closure msph --set resolution=24 --set t_end=1.5 --set spectrum.times=[] --set flow.perturbation=0.1,0.45 --set flow.relax=0,300 $NOSNAP --out $R/start-glass/variants-24 --force
# delta_les at Re 100 beside the host with the same (MCG) viscous form; msph's start in 2D.
fresh les-re100
step les-re100 $T compare cases/tgv2d.toml --closure none --closure delta_les --set sph.viscosity=monaghan_cleary $NOSNAP --out $R/les-re100 --force
fresh msph-start-2d
step msph-start-2d $T sweep cases/tgv2d-msph.toml --set sph.summation_mass=kernel_sum,uniform $NOSNAP --out $R/msph-start-2d --force
step msph-start-2d $T sweep cases/tgv2d-msph.toml --set flow.perturbation=0.45 --set flow.relax=300 $NOSNAP --out $R/msph-start-2d/glass --force
# Issue 10: the laminar wall cases converging (start-up, t = 0.25), and the turbulent channel
# with the van Driest mixing length at Δy⁺ = 2 and 4, and without a closure, from the
# mixing-length solution.
fresh walls
step walls $T sweep cases/poiseuille2d.toml --set resolution=10,20,40 --set t_end=0.25 $NOSNAP --out $R/walls/poiseuille2d --force
step walls $T sweep cases/couette2d.toml --set resolution=10,20,40 --set t_end=0.25 $NOSNAP --out $R/walls/couette2d --force
# Morris's η² = 0.01h² against 1e-4 on the same convergence (the bias that floors it).
step walls $T sweep cases/poiseuille2d.toml --set sph.eta2=0.01,1e-4 --set resolution=10,20,40 --set t_end=0.25 $NOSNAP --out $R/walls/eta2 --force
fresh channel
step channel $T compare cases/channel2d-mixing-length.toml --closure eddy_viscosity:wall=van_driest,u_tau=1,mixing_length=1000 --closure glm:wall=van_driest,u_tau=1,mixing_length=1000 --closure none $NOSNAP --out $R/channel/re180-dy2 --force
step channel $T run cases/channel2d-mixing-length.toml --set resolution=90 --set flow.periodic_length=0.16 $NOSNAP --out $R/channel/re180-dy4 --force --quiet
# k–ε with wall functions, Re_τ 1000, 20 across, run to t = 40 δ/u_τ (steady), profiles over [35, 40].
step channel $T run cases/channel2d-k-epsilon.toml --set t_end=40 --set statistics.start=35 $NOSNAP --out $R/channel/k-epsilon-re1000 --force --quiet
# The same at Re_τ 590 (first layer at y⁺ = 29.5) against the MKM 1999 DNS profile.
step channel $T run cases/channel2d-k-epsilon.toml --set flow.reynolds=590 --set 'statistics.reference="../reference/channel/mkm1999/chan590.means"' --set t_end=40 --set statistics.start=35 $NOSNAP --out $R/channel/k-epsilon-re590 --force --quiet
# Every RANS closure's U⁺(y⁺) on one plot (profiles.png) and in one table (issue 10).
ML=eddy_viscosity_wall_van_driest_u_tau_1_mixing_length_1000
step channel $T collect "$R/channel/re180-dy2/$ML=mixing length, Re_τ 180, Δy⁺ 2" "$R/channel/re180-dy4=mixing length, Re_τ 180, Δy⁺ 4" "$R/channel/re180-dy2/glm_wall_van_driest_u_tau_1_mixing_length_1000=GLM, Re_τ 180, Δy⁺ 2" "$R/channel/k-epsilon-re590=k–ε, Re_τ 590" "$R/channel/k-epsilon-re1000=k–ε, Re_τ 1000" "$R/channel/re180-dy2/none=none, Re_τ 180, Δy⁺ 2" --out $R/channel/all --force
# The same channels from rest (flow.start = "rest", issue 10): k–ε at Re_τ 1000 with small
# uniform k, ε (the plugin's k0, eps0) and with the log-layer equilibrium k, ε, to t = 150
# δ/u_τ (about 12 min each alone); the mixing length at Δy⁺ = 4 to t = 60 (about 80 min).
# readme_block's channel_rest sets them beside the solution-started runs of the channel step.
fresh channel-rest
step channel-rest $T run cases/channel2d-k-epsilon.toml --set flow.start='"rest"' --set closure.params.equilibrium=false --set t_end=150 --set statistics.start=140 $NOSNAP --out $R/channel-rest/k-epsilon --force --quiet
step channel-rest $T run cases/channel2d-k-epsilon.toml --set flow.start='"rest"' --set t_end=150 --set statistics.start=140 $NOSNAP --out $R/channel-rest/k-epsilon-eq --force --quiet
step channel-rest $T run cases/channel2d-mixing-length.toml --set flow.start='"rest"' --set resolution=90 --set flow.periodic_length=0.16 --set t_end=60 --set statistics.start=55 $NOSNAP --out $R/channel-rest/mixing-length-dy4 --force --quiet
step channel-rest $T collect "$R/channel/k-epsilon-re1000=k–ε, from the solution" "$R/channel-rest/k-epsilon=k–ε, from rest" "$R/channel-rest/k-epsilon-eq=k–ε, from rest, equilibrium k, ε" "$R/channel-rest/mixing-length-dy4=mixing length, Δy⁺ 4, from rest" --out $R/channel-rest/all --force
# The 3D channel at Re_τ 180 (issue 10), 14 across (Δx⁺ 25.7), t = 8 δ/u_τ, statistics over
# [4, 8], against MKM 1999: no closure (about an hour alone on the 2-core machine; each LES
# closure costs more, run them with `--closure sps --closure delta_les` added).
fresh channel3d
step channel3d $T compare cases/channel3d-180.toml --closure none $NOSNAP --out $R/channel3d --force
# The Smagorinsky SPS closure on it (6758 s here beside other runs; about 2 h), and both on one plot.
step channel3d $T compare cases/channel3d-180.toml --closure sps $NOSNAP --out $R/channel3d/les --force
# WALE, which vanishes in pure shear and so at a no-slip wall (about 2 h here).
step channel3d $T compare cases/channel3d-180.toml --closure sps:model=wale $NOSNAP --out $R/channel3d/wale --force
# Smagorinsky with its length damped at the walls (van Driest, u_τ the imposed 1; about 2 h here).
step channel3d $T compare cases/channel3d-180.toml --closure sps:wall=van_driest,u_tau=1 $NOSNAP --out $R/channel3d/van-driest --force
step channel3d $T collect "$R/channel3d/none=none" "$R/channel3d/les/sps=sps (Smagorinsky)" "$R/channel3d/wale/sps_model_wale=sps (WALE)" "$R/channel3d/van-driest/sps_wall_van_driest_u_tau_1=sps (Smagorinsky, van Driest)" --out $R/channel3d/all --force
# The wall neighbours' continuity form in the same channel (issue 10), the first 0.6 δ/u_τ:
# ghost velocity, its wall-normal part, the free-slip mirror (about 15 min here for the three).
fresh wall-trials
step wall-trials $T sweep cases/channel3d-180.toml --set walls.continuity=ghost,normal,mirror --set t_end=0.6 --set statistics.start=0.5 $NOSNAP --out $R/wall-trials --force
# The same choice in the 2D mixing-length channel (t = 1 δ/u_τ from its exact solution) at
# Δy⁺ = 2 and 4, where the flow is parallel and no particle comes near a wall (about 10 min).
step wall-trials $T sweep cases/channel2d-mixing-length.toml --set walls.continuity=ghost,normal $NOSNAP --out $R/wall-trials/channel2d-dy2 --force
step wall-trials $T sweep cases/channel2d-mixing-length.toml --set walls.continuity=ghost,normal --set resolution=90 --set flow.periodic_length=0.16 $NOSNAP --out $R/wall-trials/channel2d-dy4 --force
# GLM's blow-up in the channel: at Δy⁺ = 4 to t = 0.3 with its noise, without it, and with
# the Kolmogorov constant lowered from the consistency value 1.4 to 0.5 and 0.1.
fresh channel-glm
G=glm:wall=van_driest,u_tau=1,mixing_length=1000
step channel-glm $T compare cases/channel2d-mixing-length.toml --set resolution=90 --set flow.periodic_length=0.16 --set t_end=0.3 --set output.every=0.002 --closure $G --closure $G,noise=false --closure $G,c0=0.5 --closure $G,c0=0.1 $NOSNAP --out $R/channel-glm --force
# Issue 12: Lagrangian averaging. The energy budget of each model's invariant on the 8×8 field
# at Re = ∞ (t = 0.5, CFL 0.25 and 0.125, no δ-SPH, shifting or AV), then the comparisons: the
# 8×8 field to t = 10 (spectrum), the high-Re single vortex, a long Re 1e5 run (does SPH-ε
# inject energy and go unstable, as the review found?), and 3D Re 400 at 32³.
fresh lagrangian
LB="--set t_end=0.5 --set time.cfl=0.25,0.125 --set sph.delta_sph=0 --set sph.shifting=0 --set spectrum.times=[]"
for c in none sph_epsilon sph_alpha sph_epsilon:continuity=momentum; do
  step lagrangian $T sweep cases/tgv2d-8x8.toml --closure $c $LB $NOSNAP --out $R/lagrangian/budget-${c//[:=]/_} --force
done
LA="--closure none --closure sph_epsilon --closure sph_epsilon:epsilon=0.25 --closure sph_alpha"
step lagrangian $T compare cases/tgv2d-8x8.toml $LA --closure msph $NOSNAP --out $R/lagrangian/tgv2d-8x8 --force
step lagrangian $T compare cases/tgv2d-re1e4.toml $LA $NOSNAP --out $R/lagrangian/tgv2d-re1e4 --force
step lagrangian $T compare cases/tgv2d-re1e5.toml $LA $NOSNAP --out $R/lagrangian/tgv2d-re1e5 --force
step lagrangian $T compare cases/tgv2d-re1e5.toml --set resolution=50 --set t_end=20 --set output.every=0.1 $LA $NOSNAP --out $R/lagrangian/tgv2d-re1e5-long --force
# The same without δ-SPH and shifting, with the scheme of the public SPH-ε code (the smoothing
# force alone, particles moved with v) beside the complete one.
step lagrangian $T compare cases/tgv2d-re1e5.toml --set resolution=50 --set t_end=20 --set output.every=0.1 --set sph.delta_sph=0 --set sph.shifting=0 --closure none --closure sph_epsilon --closure sph_alpha --closure sph_epsilon:advection=momentum,continuity=momentum $NOSNAP --out $R/lagrangian/tgv2d-re1e5-long-plain --force
if [ -z "${SKIP_3D:-}" ]; then
  fresh lagrangian-3d
  # Re 400 (the review's Figure 2.5 set-up; none, msph and the LES closures are in les/tgv3d-re400)
  # and the 3D case itself, Re 1600 against the DNS (none and the other closures in tgv3d/).
  # sph_epsilon:continuity=momentum isolates what continuity with v̂ contributes.
  step lagrangian-3d $T compare cases/tgv3d-re400.toml --closure sph_epsilon --closure sph_alpha --closure sph_epsilon:continuity=momentum $NOSNAP --out $R/lagrangian-3d/re400 --force
  step lagrangian-3d $T compare cases/tgv3d.toml --closure sph_epsilon --closure sph_alpha $NOSNAP --out $R/lagrangian-3d/re1600 --force
fi
# Stored against computed pair geometry on the shipped and the plain scheme (same bits, different
# speed): what sets the `auto` rule (Sim::stores_geometry). Short runs; particle-steps/s is the figure.
fresh geometry
step geometry $T sweep cases/tgv2d.toml --set resolution=50,100,200 --set sph.pair_geometry=auto,stored,computed --set t_end=0.2 $NOSNAP --out $R/geometry/tgv2d --force
step geometry $T sweep cases/tgv3d.toml --set resolution=16,24,32 --set sph.pair_geometry=auto,stored,computed --set t_end=0.5 --set spectrum.times=[] $NOSNAP --out $R/geometry/tgv3d --force
step geometry $T sweep cases/tgv2d-plain.toml --set resolution=50,100,200 --set sph.pair_geometry=auto,stored,computed --set t_end=0.2 $NOSNAP --out $R/geometry/tgv2d-plain --force
step geometry $T sweep cases/tgv3d.toml --set resolution=16,24,32 --set sph.pair_geometry=auto,stored,computed --set t_end=0.5 --set sph.delta_sph=0 --set sph.shifting=0 --set spectrum.times=[] $NOSNAP --out $R/geometry/tgv3d-plain --force
# The derived fields fused into the geometry pass or in their own pass (same bits): what sets
# sph.fuse_derived = "auto" (neighbours::FUSE_MIN_BYTES). Three seeds of the start perturbation
# per setting, so that the table's medians are not one run's noise.
step geometry $T sweep cases/tgv2d.toml --set resolution=50,100 --set sph.fuse_derived=off,on --set seed=1,2,3 --set t_end=0.5 $NOSNAP --out $R/geometry/fusion-2d --force
step geometry $T sweep cases/tgv3d.toml --set resolution=16,32 --set sph.fuse_derived=off,on --set seed=1,2,3 --set t_end=0.3 --set spectrum.times=[] $NOSNAP --out $R/geometry/fusion-3d --force
# Stored against computed plain WCSPH in 2D from 200² to 1000² with the AVX2 force lanes, which
# read a stored list only: why `auto` stores there (Sim::stores_geometry). Two runs per setting.
fresh geometry-2d-lanes
step geometry-2d-lanes $T sweep cases/tgv2d-plain.toml --set resolution=200,316 --set sph.pair_geometry=auto,stored,computed --set seed=1,2 --set t_end=0.005 $NOSNAP --out $R/geometry-2d-lanes/small --force
step geometry-2d-lanes $T sweep cases/tgv2d-plain.toml --set resolution=1000 --set sph.pair_geometry=auto,stored,computed --set seed=1,2 --set t_end=3e-4 $NOSNAP --out $R/geometry-2d-lanes/1000 --force
# The kernel and h/Δx against speed and accuracy (issue 13: fewer neighbours is the largest
# speed lever; what does it cost?): the default 2D case, and 3D Re 400 at 24³ (about 20 min).
fresh kernels
step kernels $T sweep cases/tgv2d.toml --set sph.kernel=quintic,wendland_c2,wendland_c4,cubic --set sph.h_over_dx=1.0,1.2,1.3,1.5 $NOSNAP --out $R/kernels/2d --force
step kernels $T sweep cases/tgv3d-re400.toml --set resolution=24 --set sph.kernel=quintic,wendland_c2,cubic,wendland_c4 --set sph.h_over_dx=1.0,1.3 $NOSNAP --out $R/kernels/3d --force
# Why Wendland C2 loses energy at h = 1.2–1.3Δx in 2D and not at 1.0 or 1.5: one setting changed
# at a time against the default case (a few minutes; the 100² sweep most of it).
WC2="cases/tgv2d.toml --set sph.kernel=wendland_c2 --set sph.h_over_dx=1.0,1.2,1.3,1.5 $NOSNAP"
step kernels $T sweep $WC2 --set sph.shifting=0,0.5,1.0,2.0 --out $R/kernels/wc2/shifting --force
step kernels $T sweep $WC2 --set sph.delta_sph=0,0.05,0.2 --out $R/kernels/wc2/delta_sph --force
step kernels $T sweep $WC2 --set time.cfl=0.1 --out $R/kernels/wc2/cfl --force
step kernels $T sweep $WC2 --set resolution=100 --out $R/kernels/wc2/resolution --force
step kernels $T sweep $WC2 --set flow.perturbation=0.45 --set flow.relax=300 --out $R/kernels/wc2/glass --force
step kernels $T sweep $WC2 --set sph.c0=20 --out $R/kernels/wc2/c0 --force
step kernels $T sweep $WC2 --set eos.background_pressure=1.0 --out $R/kernels/wc2/background_pressure --force
step kernels $T sweep $WC2 --set sph.density=summation --out $R/kernels/wc2/summation --force
# bench/ holds the bench step's files and bench-closures' closure-*.json: each step clears its own.
if want bench; then mkdir -p $R/bench; rm -f $R/bench/bench.* $R/bench/scaling.json $R/bench/scaling.txt $R/bench/boundary.json; fi
bench() {
  $T bench --repeat 5 --scale 2 --json $R/bench/bench.json | tee $R/bench/bench.txt
  $T bench --scaling --repeat 3 --json $R/bench/scaling.json | tee $R/bench/scaling.txt
  # The plugin boundary: eddy_viscosity from its .so against the same crate linked in-process.
  cargo bench -p tsph-tests --bench boundary
}
step bench bench
# … and with a closure (δ-LES-SPH, four pair-and-particle phases per step): a cost that grows
# with N here is the chunk driver's (until 2026-12-18 it checked all n rows per chunk). Its
# own step (run by `bench` too), so that a closure-side change reruns it alone.
bench_scaling_closure() {
  mkdir -p $R/bench
  rm -f $R/bench/scaling-delta_les.*
  $T bench --scaling --repeat 3 --closure delta_les --json $R/bench/scaling-delta_les.json | tee $R/bench/scaling-delta_les.txt
}
if [ "${ONLY:-}" = bench ]; then step bench bench_scaling_closure; else step bench-scaling-delta_les bench_scaling_closure; fi
# The same with the indices-only list at every size (`auto` stores a pair phase's list while it
# fits half the machine's memory): what the lean list costs per step against N.
bench_scaling_closure_indices() {
  mkdir -p $R/bench
  rm -f $R/bench/scaling-delta_les-indices.*
  $T bench --scaling --repeat 3 --closure delta_les --set sph.pair_geometry=indices --json $R/bench/scaling-delta_les-indices.json | tee $R/bench/scaling-delta_les-indices.txt
}
step bench-scaling-delta_les-indices bench_scaling_closure_indices
# The closures' cost against the same plain case (scale 1, median of 3), in one run.
bench_closures() {
  $T bench --repeat 3 --json $R/bench/closure-none.json | tee $R/bench/closure-none.txt
  for c in sps delta_les sph_epsilon sph_alpha; do
    $T bench --repeat 3 --closure $c --json $R/bench/closure-$c.json | tee $R/bench/closure-$c.txt
  done
}
if want bench-closures; then mkdir -p $R/bench; rm -f $R/bench/closure-*; fi
step bench-closures bench_closures
# The pair-geometry layouts timed in turns on one binary (same bits checked): what sets
# sph.pair_geometry = "auto" to indexed in 3D (Sim::indexes_geometry): bench/indexed/modes.md.
step bench-geometry python3 benchmarks/modes.py --tsph $T --rounds 4 --out $R/bench/indexed \
  --case "3D default 32³=cases/tgv3d.toml:t_end=0.3,spectrum.times=[]" \
  --case "3D plain 32³=cases/tgv3d.toml:t_end=0.3,spectrum.times=[],sph.delta_sph=0,sph.shifting=0" \
  --case "2D default 50²=cases/tgv2d.toml:t_end=1" \
  --mode stored=sph.pair_geometry=stored --mode indexed=sph.pair_geometry=indexed \
  --mode computed=sph.pair_geometry=computed
# … the default case alone, ten rounds (its two layouts within the scatter above), and at 48³.
step bench-geometry python3 benchmarks/modes.py --tsph $T --rounds 10 --out $R/bench/indexed-32 \
  --case "3D default 32³=cases/tgv3d.toml:t_end=0.3,spectrum.times=[]" \
  --mode stored=sph.pair_geometry=stored --mode indexed=sph.pair_geometry=indexed
step bench-geometry python3 benchmarks/modes.py --tsph $T --rounds 3 --out $R/bench/indexed-48 \
  --case "3D default 48³=cases/tgv3d.toml:t_end=0.15,resolution=48,spectrum.times=[]" \
  --mode stored=sph.pair_geometry=stored --mode indexed=sph.pair_geometry=indexed
# … and at 64³, the review's resolution (23 steps; the stored list holds 2.6 GB at peak).
step bench-geometry python3 benchmarks/modes.py --tsph $T --rounds 3 --out $R/bench/indexed-64 \
  --case "3D default 64³=cases/tgv3d.toml:t_end=0.05,resolution=64,spectrum.times=[]" \
  --mode stored=sph.pair_geometry=stored --mode indexed=sph.pair_geometry=indexed
# The indexed list with W and F against without (`indices`: each pass recomputes the kernel;
# `auto` in 3D with the quintic), timed in turns: what sets `auto` to indices.
step bench-indices python3 benchmarks/modes.py --tsph $T --rounds 10 --out $R/bench/indices \
  --case "3D default 32³=cases/tgv3d.toml:t_end=0.3,spectrum.times=[]" \
  --case "3D plain 32³=cases/tgv3d.toml:t_end=0.3,spectrum.times=[],sph.delta_sph=0,sph.shifting=0" \
  --mode indexed=sph.pair_geometry=indexed --mode indices=sph.pair_geometry=indices
# … and at 64³ (23 steps), the review's resolution, whose list is larger than the L3 either way.
step bench-indices python3 benchmarks/modes.py --tsph $T --rounds 3 --out $R/bench/indices-64 \
  --case "3D default 64³=cases/tgv3d.toml:t_end=0.05,resolution=64,spectrum.times=[]" \
  --mode indexed=sph.pair_geometry=indexed --mode indices=sph.pair_geometry=indices
# The 3D force loop in eight AVX-512 lanes (physics/lanes8.rs) against four (TSPH_SIMD=avx2),
# timed in turns on one binary: bench/lanes8/modes.md.
step bench-lanes8 python3 benchmarks/modes.py --tsph $T --rounds 8 --out $R/bench/lanes8 \
  --case "3D default 32³=cases/tgv3d.toml:t_end=0.3" \
  --case "3D plain 32³=cases/tgv3d.toml:t_end=0.3,sph.delta_sph=0,sph.shifting=0" \
  --simd four=avx2 --simd eight=on
# This tsph against the revision before issue 13's 2026-12-20 changes, timed in turns on one host
# (its speed moves by tens of per cent between days and between runs): bench/ab/ab.md.
step bench-ab env ROUNDS=6 SAME_BITS="cases/tgv2d.toml cases/tgv3d.toml:t_end=0.3 cases/poiseuille2d.toml:t_end=0.5" TSPH_BIN=$T benchmarks/ab.sh 494706b
# This session's changes (the 2D force lanes, the Verlet build without its serial pass) against
# fc66efc in turns: bench/ab-fc66efc/ab.md (the committed run's base was fc66efc's tree with an
# inert trial flag, see README; this step builds a clean fc66efc in its own worktree).
step bench-ab-fc66efc env ROUNDS=6 SAME_BITS="cases/tgv2d.toml cases/tgv3d.toml:t_end=0.3 cases/poiseuille2d.toml:t_end=0.5" TSPH_BIN=$T OUT=$R/bench/ab-fc66efc WT=target/ab-worktree-fc66efc benchmarks/ab.sh fc66efc
# This session's 2D geometry and derived lanes and the 2D `auto` rule against f5a2028, in turns.
step bench-ab-f5a2028 env ROUNDS=4 SAME_BITS="cases/tgv2d.toml cases/tgv3d.toml:t_end=0.3 cases/poiseuille2d.toml:t_end=0.5" TSPH_BIN=$T OUT=$R/bench/ab-f5a2028 WT=target/ab-worktree-f5a2028 benchmarks/ab.sh f5a2028
# Builds revision $1 in its own worktree (target/ab-worktree-$1) unless built: the base of an
# A/B in turns, with its plugins beside its tsph (each binary loads its own: tsph-sdk 0.6
# refuses the plugins of 0.5 and 0.5 hosts refuse 0.6's).
worktree_build() {
  local wt=target/ab-worktree-$1
  [ -x $wt/target/release/tsph ] && [ -e $wt/target/release/libeddy_viscosity.so ] && return 0
  git worktree remove --force $wt 2>/dev/null || rm -rf $wt
  git worktree prune
  git worktree add --detach $wt $1
  (cd $wt && cargo build --release --workspace)
}
# This session's geometry-pass changes (kernel blocks of 16/8/4, non-temporal W/F stores, two
# blocks per turn in the lanes) against b5a641e: `tsph run` of the default cases, the two
# builds in turns (benchmarks/modes.py --binary; b5a641e built in its own worktree).
WT_B5=target/ab-worktree-b5a641e
want bench-turns-b5a641e && worktree_build b5a641e
step bench-turns-b5a641e python3 benchmarks/modes.py --out $R/bench/turns-b5a641e --rounds 8 --case "3D default 32³=cases/tgv3d.toml:t_end=0.5" --case "2D default 50²=cases/tgv2d.toml:t_end=1" --binary base=$WT_B5/target/release/tsph --binary new=$T
# This session's geometry pass (row8) and force-loop blocks against 194c499, the two builds
# in turns (194c499 built in its own worktree; each loads the plugins built beside it).
WT_194=target/ab-worktree-194c499
want bench-turns-194c499 && worktree_build 194c499
step bench-turns-194c499 python3 benchmarks/modes.py --out $R/bench/turns-194c499 --rounds 8 --case "3D default 32³=cases/tgv3d.toml:t_end=0.5" --case "3D eddy viscosity 32³=cases/tgv3d-eddy.toml:t_end=0.3" --case "2D default 50²=cases/tgv2d.toml:t_end=1" --binary base=$WT_194/target/release/tsph --binary new=$T
# The diagnostics' ∇u in AVX-512 lanes (lanes8::grad_v8) against 9a0f18a, the head before it,
# the two builds in turns (9a0f18a built in its own worktree; each loads the plugins built
# beside it). The steps' code is the same in both: the output phase (energy.csv rows) holds
# the change.
WT_9A=target/ab-worktree-9a0f18a
want bench-turns-9a0f18a && worktree_build 9a0f18a
step bench-turns-9a0f18a python3 benchmarks/modes.py --out $R/bench/turns-9a0f18a --rounds 8 --case "3D default 32³=cases/tgv3d.toml:t_end=0.5" --case "3D eddy viscosity 32³=cases/tgv3d-eddy.toml:t_end=0.3" --case "2D default 50²=cases/tgv2d.toml:t_end=1" --binary base=$WT_9A/target/release/tsph --binary new=$T
# SDK 0.6's pair-phase windows: a closure with a pair phase (δ-LES) over each pair-geometry
# layout, one binary in turns: the stored list (auto's choice while it fits half the machine's
# memory), the indexed one (W and F kept) and indices (the kernel recomputed), whose pair
# phase gets each chunk's geometry written into a scratch window. 8 steps at 100³ (10⁶
# particles) time the start as much as the steps; bench-scaling-delta_les times steps.
step bench-pair-window python3 benchmarks/modes.py --tsph $T --out $R/bench/pair-window --rounds 3 \
  --case "3D δ-LES 32³=cases/tgv3d.toml:closure.name=delta_les,t_end=0.2" \
  --case "3D δ-LES 100³=cases/tgv3d.toml:closure.name=delta_les,resolution=100,t_end=0.01,output.snapshots=false" \
  --mode stored=sph.pair_geometry=stored --mode indexed=sph.pair_geometry=indexed \
  --mode indices=sph.pair_geometry=indices --mode auto=sph.pair_geometry=auto
# The force loop's closure term sets (ef2f286: δ-LES's inviscid set and SPH-ε/α's without
# continuity in lanes, mSPH's loop visiting no pair) against 18c3cce, the head before them,
# the two builds in turns (18c3cce built in its own worktree; each loads the plugins beside it).
WT_18=target/ab-worktree-18c3cce
want bench-turns-18c3cce && worktree_build 18c3cce
step bench-turns-18c3cce python3 benchmarks/modes.py --out $R/bench/turns-18c3cce --rounds 4 \
  --case "3D δ-LES 32³=cases/tgv3d.toml:closure.name=delta_les,t_end=0.2,spectrum.times=[]" \
  --case "3D δ-LES 32³ indices=cases/tgv3d.toml:closure.name=delta_les,t_end=0.2,spectrum.times=[],sph.pair_geometry=indices" \
  --case "2D δ-LES 100²=cases/tgv2d.toml:closure.name=delta_les,resolution=100,t_end=0.2" \
  --case "3D SPH-ε 32³=cases/tgv3d.toml:closure.name=sph_epsilon,t_end=0.2,spectrum.times=[]" \
  --case "3D mSPH 32³=cases/tgv3d-msph.toml:t_end=0.2,spectrum.times=[]" \
  --case "2D mSPH 100²=cases/tgv2d-msph.toml:resolution=100,t_end=0.2" \
  --binary base=$WT_18/target/release/tsph --binary new=$T
# The 3D cell order (rows of cells along x in a Hilbert curve over (y, z)) against 64ab617,
# the head before it, the two builds in turns (64ab617 built in its own worktree). Not the same
# bits in 3D (the neighbours' summation order follows the particle order): the table gives the
# largest relative difference of E(t); 2D's order is unchanged, the same bits.
WT_64=target/ab-worktree-64ab617
want bench-turns-64ab617 && worktree_build 64ab617
step bench-turns-64ab617 python3 benchmarks/modes.py --out $R/bench/turns-64ab617 --rounds 4 --bits-may-differ \
  --case "3D default 32³=cases/tgv3d.toml:t_end=0.3,spectrum.times=[]" \
  --case "3D default 64³=cases/tgv3d.toml:resolution=64,t_end=0.1,spectrum.times=[]" \
  --case "3D default 100³=cases/tgv3d.toml:resolution=100,t_end=0.03,spectrum.times=[]" \
  --case "2D default 100²=cases/tgv2d.toml:resolution=100,t_end=0.5" \
  --binary base=$WT_64/target/release/tsph --binary new=$T
# Computed pair geometry in the SIMD lanes (the Verlet list read as an indexed list, the
# derived lanes over a per-thread scratch) against c3bc9ef, the head before it, in turns; the
# default 3D case at 10⁶ with `computed` (auto's choice past 4 GiB of list) and with auto's
# indices beside it. The same bits.
WT_C3=target/ab-worktree-c3bc9ef
want bench-turns-c3bc9ef && worktree_build c3bc9ef
step bench-turns-c3bc9ef python3 benchmarks/modes.py --out $R/bench/turns-c3bc9ef --rounds 3 \
  --case "3D default 100³ computed=cases/tgv3d.toml:resolution=100,t_end=0.01,spectrum.times=[],sph.pair_geometry=computed" \
  --case "3D default 100³=cases/tgv3d.toml:resolution=100,t_end=0.01,spectrum.times=[]" \
  --binary base=$WT_C3/target/release/tsph --binary new=$T
# Plain WCSPH in 3D (one pair pass), the layouts in turns on one binary now that the computed
# geometry runs in the lanes: computed (no geometry pass; the force loop over the Verlet list)
# against auto's indices (a geometry pass, then the force loop over the active list).
step bench-plain-layouts python3 benchmarks/modes.py --tsph $T --rounds 3 --out $R/bench/plain-layouts \
  --case "3D plain 32³=cases/tgv3d.toml:t_end=0.3,spectrum.times=[],sph.delta_sph=0,sph.shifting=0" \
  --case "3D plain 64³=cases/tgv3d.toml:resolution=64,t_end=0.1,spectrum.times=[],sph.delta_sph=0,sph.shifting=0" \
  --case "3D plain 100³=cases/tgv3d.toml:resolution=100,t_end=0.01,spectrum.times=[],sph.delta_sph=0,sph.shifting=0" \
  --mode indices=sph.pair_geometry=indices --mode computed=sph.pair_geometry=computed
# The review's 3D case at 10⁷ particles (215³ = 9.94×10⁶), four steps: what it needs of this
# machine's 24 GiB (peak RSS in summary.json; under auto the geometry is computed there) and
# what a step costs. Its 1.5 GB checkpoint is removed.
fresh tgv3d-215
step tgv3d-215 $T run cases/tgv3d.toml --set resolution=215 --set t_end=0.002 --set output.every=0.001 --set spectrum.times=[] $NOSNAP --out $R/tgv3d-215 --force
want tgv3d-215 && rm -f $R/tgv3d-215/checkpoint.tsph
# The same revision built for x86-64-v3 (AVX2, FMA available but not contracted: the same bits)
# against the portable build: bench/ab-v3/ab.md.
step bench-ab-v3 env ROUNDS=4 SAME_BITS="cases/tgv2d.toml cases/tgv3d.toml:t_end=0.3 cases/poiseuille2d.toml:t_end=0.5" BASE_BIN=$T NEW_TARGET=target/v3 NEW_RUSTFLAGS="-C target-cpu=x86-64-v3" OUT=$R/bench/ab-v3 benchmarks/ab.sh HEAD
# PySPH 1.0b2 beside tsph on the same case and machine (installs PySPH into
# benchmarks/pysph/.venv the first time, about 4 min; then about 3 min of runs).
step peer env OUT=$R/peer TSPH_BIN=$T benchmarks/pysph/run.sh
# Run folders hold snapshots and checkpoints: keep the tables, plots and per-run summaries and
# energy/spectrum files, drop the bulky state.
# (unstable_particles.vtu, the state an instability report points at, is kept: it is small, and
# a one-step run must not delete another step's committed report.)
find $R -name 'checkpoint.tsph' -delete -o \( -name '*.vtu' ! -name 'unstable_particles.vtu' \) -delete -o -name '*.pvd' -delete
ONLY= step readme python3 $R/readme_block.py
