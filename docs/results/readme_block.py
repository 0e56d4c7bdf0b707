#!/usr/bin/env python3
"""Writes docs/results/readme_block.md from the tables under docs/results/ and copies it into
README.md between the markers `<!-- results:begin -->` and `<!-- results:end -->`.

Every figure in the README's results section comes from here; `--check` only verifies that the
README holds the current block (tests/results.rs runs it).
"""
import csv
import json
import math
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


def rows(path):
    p = os.path.join(HERE, path)
    if not os.path.exists(p):
        return None
    with open(p, newline="") as f:
        return list(csv.DictReader(f))


def num(r, key):
    try:
        return float(r.get(key, ""))
    except ValueError:
        return None


def pct(x, signed=True):
    if x is None:
        return "–"
    return f"{100 * x:+.2f} %" if signed else f"{100 * x:.2f} %"


def sci(x):
    if x is None:
        return "–"
    m, e = f"{x:.2e}".split("e")
    return f"{m}×10^{int(e)}"


def energy_ratio(run_dir):
    """E(t_end)/E(0) from a run's energy.csv."""
    p = os.path.join(HERE, run_dir, "energy.csv")
    if not os.path.exists(p):
        return None
    with open(p, newline="") as f:
        es = [float(r["kinetic_energy"]) for r in csv.DictReader(f)]
    return es[-1] / es[0] if es else None


def run_folder(label):
    """The folder `tsph compare` runs a variant in (`sps:model=wale` → `sps_model_wale`)."""
    return "".join(c if (c.isascii() and c.isalnum()) or c in "_-." else "_" for c in label)


def run_summary(run_dir):
    p = os.path.join(HERE, run_dir, "summary.json")
    return json.load(open(p)) if os.path.exists(p) else {}


def binaries(*folders):
    """`; binary X` (or `binaries X, Y`) naming the tsph builds whose runs a compare's folders
    hold (each run's summary.json), so that a table's throughput is read against its build,
    or a warning where the runs predate summary.json's `machine` block."""
    seen = []
    for folder in folders:
        for r in rows(f"{folder}/compare.csv") or []:
            c = run_summary(f"{folder}/{run_folder(r['label'])}").get("machine", {}).get("git_commit")
            if c and c not in seen:
                seen.append(c)
    if not seen:
        return "; an older build, which summary.json did not yet name: its throughput is not today's"
    return f"; {'binary' if len(seen) == 1 else 'binaries'} {', '.join(seen)}"


def table(header, body):
    cell = lambda c: str(c).replace("|", "\\|")  # a bare | inside a cell would split it
    out = ["| " + " | ".join(map(cell, header)) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(map(cell, r)) + " |" for r in body]
    return "\n".join(out)


def tgv2d():
    rs = rows("tgv2d/compare.csv")
    if not rs:
        return ""
    body = [[r["closure"], r["verdict"], sci(num(r, "particle_steps_per_s")),
             pct(num(r, "error_decay_rate")), pct(num(r, "error_kinetic_energy")),
             pct(num(r, "error_velocity_l2"), False), f'{num(r, "momentum_drift") or 0:.1e}']
            for r in rs]
    return ("2D Taylor–Green, Re = 100, 50², t = 2 (`tgv2d/compare.csv`; closure parameters are "
            f"the plugins' defaults{binaries('tgv2d')}):\n\n" + table(
                ["closure", "verdict (10 %)", "particle-steps/s", "decay-rate error",
                 "E(2)/E_exact − 1", "velocity L2", "momentum drift"], body))


def sweep(path, title, keys):
    rs = rows(path)
    if not rs:
        return ""
    body = [[r["label"].replace(" output.snapshots=false", ""), r["verdict"]]
            + [pct(num(r, k)) for k in keys] for r in rs]
    return title + "\n\n" + table(["variant", "verdict (10 %)"] + [k.replace("error_", "") for k in keys], body)


def eight():
    rs = rows("tgv2d-8x8/compare.csv")
    if not rs:
        return ""
    body = []
    for r in rs:
        ratio = energy_ratio(os.path.join("tgv2d-8x8", r["label"]))
        slope = num(r, "spectrum_slope")
        body.append([r["closure"], r["status"], f"{ratio:.3f}" if ratio else "–",
                     f"{slope:+.2f}" if slope is not None else "–",
                     f'{num(r, "momentum_drift") or 0:.1e}'])
    return ("2D 8×8 vortices, Re = ∞, 64², t = 10, energy-growth stop off as the case ships "
            "(`tgv2d-8x8/compare.csv`; the exact solution keeps E(t) = E(0)):\n\n" + table(
                ["closure", "status", "E(10)/E(0)", "spectrum slope (k⁻³ expected)", "momentum drift"], body))


def tgv3d(folder="tgv3d", res="32³"):
    rs = rows(f"{folder}/compare.csv")
    if not rs:
        return ""
    body = [[r["closure"], r["verdict"], sci(num(r, "particle_steps_per_s")),
             f'{num(r, "error_dissipation_l2"):.2f}' if num(r, "error_dissipation_l2") is not None else "–",
             pct(num(r, "error_dissipation_peak")),
             f'{num(r, "error_dissipation_peak_time"):+.2f}' if num(r, "error_dissipation_peak_time") is not None else "–",
             f'{num(r, "spectrum_slope"):+.2f}' if num(r, "spectrum_slope") is not None else "–"]
            for r in rs]
    return (f"3D Taylor–Green, Re = 1600, {res}, t = 10, against the 512³ DNS (`{folder}/compare.csv`"
            f"{binaries(folder)}):\n\n"
            + table(["closure", "verdict (10 %)", "particle-steps/s", "ε(t) L2 error", "ε peak error",
                     "peak time error", "E(k) slope"], body))


def tgv3d_cfl():
    """The 3D default case at 32³ to t = 10 swept over C_cfl (`tgv3d-cfl/sweep.csv`): what the
    time step costs in accuracy, against PHYSICS.md §1.7's C_cfl = 0.25."""
    rs = rows("tgv3d-cfl/sweep.csv")
    if not rs:
        return ""
    cfl = lambda r: float(r["label"].split("time.cfl=")[1].split()[0])
    rs.sort(key=cfl)
    base = next((r for r in rs if cfl(r) == 0.25), None)
    if base is None:
        return ""
    l2_0, n0 = num(base, "error_dissipation_l2"), num(base, "steps")
    body, held, ok = [], None, True
    for r in rs:
        l2 = num(r, "error_dissipation_l2")
        rel = (l2 - l2_0) / l2_0 if l2 is not None and r["status"] == "complete" else None
        # Held: this step and every smaller one within 1 % of C_cfl 0.25's error.
        ok = ok and rel is not None and abs(rel) <= 0.01
        held = r if ok else held
        body.append([f"{cfl(r):g}", r["status"], f'{num(r, "steps"):.0f}', f'{num(r, "wall_s"):.0f}',
                     sci(num(r, "particle_steps_per_s")),
                     f"{l2:.4f}" if l2 is not None else "–", pct(rel),
                     pct(num(r, "error_dissipation_peak")),
                     f'{num(r, "error_dissipation_peak_time"):+.2f}' if num(r, "error_dissipation_peak_time") is not None else "–"])
    sm = run_summary(os.path.join("tgv3d-cfl", "run000"))
    text = ("The time step's cost in accuracy: the 3D default case at 32³ to t = 10 with C_cfl from "
            "PHYSICS.md §1.7's 0.25 up (`tgv3d-cfl/sweep.csv`, make.sh step `tgv3d-cfl`, binary "
            f"{sm.get('machine', {}).get('git_commit', '?')}, {sm.get('threads', '?')} threads):\n\n"
            + table(["C_cfl", "status", "steps", "wall s", "particle-steps/s", "ε(t) L2 error",
                     "L2 error ÷ C_cfl 0.25's − 1", "ε peak error", "peak time error"], body))
    if held is not None and cfl(held) > 0.25:
        text += (f"\n\nThe largest C_cfl up to which the ε(t) L2 error stays within 1 % of 0.25's is {cfl(held):g}, "
                 f"in {num(held, 'steps') / n0:.2f}× the steps.")
    times = [num(r, "error_dissipation_peak_time") for r in rs if r["status"] == "complete"]
    times = [t for t in times if t is not None]
    if times:
        text += (f" The peak-time error spans {min(times):+.2f} to {max(times):+.2f} over the sweep, "
                 f"{max(times) - min(times):.2f} time units.")
    return text + cfl_closures() + cfl_64()


def cfl_closures():
    """The 32³ table's closures at C_cfl 0.5 (`tgv3d-cfl/closures/compare.csv`) and, where run,
    0.125 (`tgv3d-cfl-small/compare.csv`) against the same at 0.25 (`tgv3d/compare.csv`)."""
    a, b = rows("tgv3d/compare.csv"), rows("tgv3d-cfl/closures/compare.csv")
    if not a or not b:
        return ""
    small = {r["label"]: r for r in rows("tgv3d-cfl-small/compare.csv") or []}
    by_b = {r["label"]: r for r in b}
    l2 = lambda r: num(r, "error_dissipation_l2") if r and r["status"] == "complete" else None
    f4 = lambda x: f"{x:.4f}" if x is not None else "–"
    rel = lambda x, y: pct(x / y - 1) if x is not None and y else "–"
    peak = lambda r: pct(num(r, "error_dissipation_peak")) if r else "–"
    body = []
    for q in a:
        lo, hi = small.get(q["label"]), by_b.get(q["label"])
        if hi is None:
            continue
        body.append([q["closure"], f4(l2(lo)), f4(l2(q)), f4(l2(hi)), rel(l2(lo), l2(q)), rel(l2(hi), l2(q)),
                     f"{peak(lo)} / {peak(q)} / {peak(hi)}",
                     f'{num(q, "steps"):.0f} → {num(hi, "steps"):.0f}'])
    files = "`tgv3d-cfl-small/compare.csv`, " if small else ""
    return ("\n\nThe 32³ table's closures at C_cfl 0.125, 0.25 and 0.5 (" + files
            + "`tgv3d/compare.csv`, `tgv3d-cfl/closures/compare.csv`"
            f"{binaries('tgv3d-cfl/closures', *(['tgv3d-cfl-small'] if small else []))}; "
            "– where not run):\n\n"
            + table(["closure", "ε(t) L2 error, 0.125", "0.25", "0.5", "0.125 against 0.25",
                     "0.5 against 0.25", "ε peak error, 0.125 / 0.25 / 0.5", "steps, 0.25 → 0.5"], body))


def cfl_64():
    """The 64³ run at a larger C_cfl (`tgv3d-64-cfl/summary.json`) against the default one
    (`tgv3d-64/none/summary.json`): steps, wall, phases, errors."""
    a, b = run_summary("tgv3d-64/none"), run_summary("tgv3d-64-cfl")
    if a.get("status") != "complete" or not b.get("status"):
        return ""
    ea, eb = a["errors"], b.get("errors") or {}
    text = (f"\n\nAt 64³ (`tgv3d-64-cfl/summary.json`, binary {b['machine']['git_commit']}, "
            f"{b['threads']} threads): status {b['status']}, {b['steps']} steps against {a['steps']} at C_cfl 0.25 "
            f"(`tgv3d-64/none/summary.json`, binary {a['machine']['git_commit']}), "
            f"{b['wall_seconds'] / 60:.1f} min of wall against {a['wall_seconds'] / 60:.1f} "
            f"({b['wall_seconds'] / a['wall_seconds']:.2f}×; force loop {b['phase_seconds']['forces']:.0f} s against "
            f"{a['phase_seconds']['forces']:.0f}, list builds {b['phase_seconds']['list_build']:.0f} s against "
            f"{a['phase_seconds']['list_build']:.0f}: the builds follow the particles' travel, not the steps).")
    if eb.get("dissipation_l2") is not None:
        rel = eb["dissipation_l2"] / ea["dissipation_l2"] - 1
        text += (f" ε(t) L2 error {eb['dissipation_l2']:.4f} against {ea['dissipation_l2']:.4f} ({pct(rel)}), "
                 f"peak error {pct(eb['dissipation_peak'])} against {pct(ea['dissipation_peak'])}, "
                 f"peak time error {eb['dissipation_peak_time']:+.2f} against {ea['dissipation_peak_time']:+.2f}.")
    return text


def high_re_2d(fa, fb, title):
    a, b = rows(f"{fa}/compare.csv"), rows(f"{fb}/compare.csv")
    if not a or not b:
        return ""
    by_b = {r["label"]: r for r in b}
    body = []
    for r in a:
        q = by_b.get(r["label"], {})
        body.append([r["label"], sci(num(r, "particle_steps_per_s")),
                     pct(num(r, "error_kinetic_energy")), pct(num(r, "error_velocity_l2"), False),
                     pct(num(q, "error_kinetic_energy")), pct(num(q, "error_velocity_l2"), False)])
    return (f"{title} on the single-mode 2D Taylor–Green vortex at high Re, 100², t = 2 "
            f"(`{fa}/compare.csv`, `{fb}/compare.csv`; the exact E(2)/E(0) is "
            f"0.9689 and 0.9968{binaries(fa, fb)}):\n\n" + table(
                ["variant", "particle-steps/s (Re 10⁴)", "E(2) error, Re 10⁴", "velocity L2, Re 10⁴",
                 "E(2) error, Re 10⁵", "velocity L2, Re 10⁵"], body))


def les_2d():
    return high_re_2d("les/tgv2d-re1e4", "les/tgv2d-re1e5", "LES closures")


def les_200(re="1e5", parts=("les-200", "les-200/others")):
    """The single-mode vortex at Re `re`, 100² and 200², for the closures run at both."""
    lo = {r["label"]: r for r in rows(f"les/tgv2d-re{re}/compare.csv") or []}
    parts = [f for f in parts if rows(f + "/compare.csv")]
    hi = [r for f in parts for r in rows(f + "/compare.csv")]
    if not hi:
        return ""
    files = ", ".join(f"`{f}/compare.csv`" for f in parts)
    e = energy_series(f"{parts[0]}/{run_folder(hi[0]['label'])}", "kinetic_energy_exact") or [(1.0,)]
    body = [[r["label"], pct(num(lo.get(r["label"], {}), "error_kinetic_energy")),
             pct(num(lo.get(r["label"], {}), "error_velocity_l2"), False), pct(num(r, "error_kinetic_energy")),
             pct(num(r, "error_velocity_l2"), False)] for r in hi]
    exp = {"1e5": "10⁵", "1e4": "10⁴"}.get(re, re)
    return (f"The single-mode vortex at Re {exp}, t = 2, at 100² (`les/tgv2d-re{re}/compare.csv`) and 200² "
            f"({files}; the exact E(2)/E(0) is {e[-1][0] / e[0][0]:.4f}; the 200² runs shared the machine, so "
            "their wall times in that file are not a cost figure):\n\n" + table(
                ["variant", "E(2) error, 100²", "velocity L2, 100²", "E(2) error, 200²", "velocity L2, 200²"],
                body))


def refits(path):
    """`tsph slope`'s CSV: run folder (its label) → (k_min, k_max, slope)."""
    return {r["label"]: (int(r["k_min"]), int(r["k_max"]), num(r, "slope")) for r in rows(path) or []}


def eight_by_eight(folders, title, total=False, slopes=None):
    """`total`: add E_tot(10)/E_tot(0), kinetic + EOS + model energy, the inviscid invariant.
    `slopes`: a `tsph slope` CSV refitting the runs over one band, as a column (tsph fits k up
    to N/4, so runs at different resolutions have their own slopes over different wavenumbers)."""
    body = []
    folders = [(f, res) for f, res in folders if rows(f + "/compare.csv")]
    refit = refits(slopes) if slopes else {}
    common = next(iter({v[:2] for v in refit.values()}), None)
    for folder, res in folders:
        for r in rows(folder + "/compare.csv"):
            run = os.path.join(folder, run_folder(r["label"]))
            ratio = energy_ratio(run)
            slope = num(r, "spectrum_slope")
            sp = run_summary(run).get("spectrum") or {}
            fit = f'{sp["k_min"]:g}–{sp["k_max"]:g}' if sp.get("k_min") is not None else "–"
            # The largest Mach number: a run can end "complete" far outside weak compressibility.
            mach = max((m for (m,) in energy_series(run, "max_mach") or []), default=None)
            row = [r["label"], f"{res}²", r["status"], f"{ratio:.3f}" if ratio else "–",
                   f"{slope:+.2f}" if slope is not None else "–", fit,
                   f"{mach:.2f}" if mach is not None else "–"]
            if common:
                c = refit.get(run, (None, None, None))[2]
                row.insert(6, f"{c:+.2f}" if c is not None else "–")
            if total:
                e = energy_series(run, "total_energy")
                row.append(f"{e[-1][0] / e[0][0]:.3f}")
            row.append(wall_cell(run, r))
            body.append(row)
    if not body:
        return ""
    names = ", ".join(f"`{f}/compare.csv`" for f, _ in folders) + (f", `{slopes}`" if common else "")
    head = ["variant", "resolution", "status", "E(10)/E(0)", "spectrum slope (k⁻³ expected)",
            "fit range k"]
    if common:
        head.append(f"slope over k = {common[0]:g}–{common[1]:g}")
    return (f"{title} on the 8×8 vortices, Re = ∞, t = 10 ({names}; the exact solution keeps "
            "E(10) = E(0)):\n\n"
            + table(head + ["max Mach"] + (["E_tot(10)/E_tot(0)"] if total else []) + ["wall s"], body))


def les_8x8():
    return eight_by_eight([("les/tgv2d-8x8", 64), ("les-8x8-128/none", 128), ("les-8x8-128/rest", 128),
                           ("les-8x8-128", 128), ("les-8x8-256", 256)],
                          "LES closures", slopes="les-8x8-256/slopes-k7-16.csv")


def les_dt():
    """δ-LES-SPH's density-diffusion step bound `dt_diffusion` (`les-dt-8x8`: tsph compare)."""
    rs = rows("les-dt-8x8/compare.csv")
    if not rs:
        return ""
    body = []
    for r in rs:
        run = os.path.join("les-dt-8x8", run_folder(r["label"]))
        ratio = energy_ratio(run) if r["status"] == "complete" else None
        slope = num(r, "spectrum_slope")
        kv = dict(x.split("=", 1) for x in r["label"].split(":")[1:])
        body.append([kv.get("dt_diffusion", "0.125 (default)"), r["status"], f'{num(r, "steps"):.0f}',
                     f"{ratio:.3f}" if ratio else "–", f"{slope:+.2f}" if slope is not None else "–",
                     wall_cell(run, r)])
    return ("δ-LES-SPH's density-diffusion step bound dt ≤ C h²/ν_δ (`closure.params.dt_diffusion`, "
            "C = 0: no bound) on the 8×8 vortices at 64², Re = ∞, t = 10 (`les-dt-8x8/compare.csv`; "
            "slope over k = 7–16; wall s beside a background run):\n\n" + table(
                ["C", "status", "steps", "E(10)/E(0)", "spectrum slope", "wall s"], body))


def les_viscosity():
    """δ-LES-SPH's viscous operator, MCG (the paper's, default) against Morris (`les-viscosity`)."""
    cases = [("poiseuille2d", "Poiseuille start-up, t = 0.25"),
             ("poiseuille2d-host-mcg", "Poiseuille start-up, t = 0.25, host's MCG form"),
             ("poiseuille2d-parts", "Poiseuille start-up, t = 0.25, δ-LES-SPH's parts one by one"),
             ("poiseuille2d-steady", "Poiseuille, t = 1 (steady)"),
             ("couette2d", "Couette start-up, t = 0.25"), ("tgv2d", "Taylor–Green Re 100, 50², t = 2"),
             ("tgv2d-re1e4", "Taylor–Green Re 10⁴, 100², t = 2")]
    body = []
    for folder, what in cases:
        for r in rows(f"les-viscosity/{folder}/compare.csv"):
            v, e = num(r, "error_velocity_l2"), num(r, "error_kinetic_energy")
            body.append([what, r["label"], r["status"], f"{v:.4f}" if v is not None else "–",
                         pct(e) if e is not None else "–", f'{num(r, "steps"):.0f}'])
    if not body:
        return ""
    return ("δ-LES-SPH's viscous operator where viscosity sets the flow: the paper's Monaghan–Cleary–"
            "Gingold form (default) against Morris's (`closure.params.viscosity`); the wall cases 20 "
            "across (`les-viscosity/*/compare.csv`):\n\n" + table(
                ["case", "variant", "status", "velocity L2", "E error", "steps"], body)
            + viscous_step())


def viscous_step():
    """The host's viscous operators against the viscous step factor (`les-viscosity/poiseuille2d-dt`)."""
    body = []
    for r in rows("les-viscosity/poiseuille2d-dt/sweep.csv") or []:
        kv = dict(w.split("=", 1) for w in r["label"].split()[1:] if "=" in w)
        form, c = kv["sph.viscosity"], float(kv["time.viscous"])
        kappa = 3.0 if form == "monaghan_cleary" else 1.0
        v, e = num(r, "error_velocity_l2"), num(r, "error_kinetic_energy")
        body.append([form, f"{c:g}", f"{c / kappa:.3f}", f'{num(r, "steps"):.0f}',
                     f"{v:.4f}", pct(e)])
    if not body:
        return ""
    return ("\n\nThe viscous time step each host operator needs (Poiseuille start-up, t = 0.25, "
            "`les-viscosity/poiseuille2d-dt/sweep.csv`): the bound is C_ν h²/(κν), κ = 1 for Morris's "
            "form and 3 for MCG's (past a form's limit the force bound C_f √(h/|a|) shortens the step):\n\n" + table(
                ["operator", "C_ν (`time.viscous`)", "C_ν/κ", "steps", "velocity L2", "E error"], body))


def wall_cell(run_dir, r):
    """A run's wall seconds; for one completed from a checkpoint (`summary-interrupted.json`
    beside its summary, the part before the stop), both parts, `before + restart`; `? + restart`
    when the first part left no summary (its process was killed)."""
    restarted = run_summary(run_dir).get("restarted_from")
    before = restarted and json_or_none(os.path.join(HERE, run_dir, "summary-interrupted.json"))
    now = num(r, "wall_s") or 0
    if restarted and not before:
        return f"? + {now:.0f}"
    return f"{before['wall_seconds']:.0f} + {now:.0f}" if before else f"{now:.0f}"


def json_or_none(path):
    return json.load(open(path)) if os.path.exists(path) else None


def re400(folder, res="32³", extra=()):
    rs = [(r, f"{folder}/{run_folder(r['label'])}") for r in rows(f"{folder}/compare.csv") or []]
    extra = [(f, start) for f, start in extra if rows(f"{f}/compare.csv")]
    for f, start in extra:
        rs += [(dict(r, label=f"{r['label']} ({start})"), f"{f}/{run_folder(r['label'])}")
               for r in rows(f"{f}/compare.csv")]
    if not rs:
        return ""
    f2 = lambda r, k: f"{num(r, k):+.2f}" if num(r, k) is not None else "–"
    body = [[r["label"], r["status"], sci(num(r, "particle_steps_per_s")),
             f2(r, "error_dissipation_l2"), pct(num(r, "error_dissipation_peak")),
             f2(r, "error_dissipation_peak_time"), wall_cell(d, r)] for r, d in rs]
    files = ", ".join(f"`{f}/compare.csv`" for f in [folder] + [f for f, _ in extra])
    return (f"3D Taylor–Green, Re = 400, {res}, t = 10, against the N = 128 pseudo-spectral curve "
            f"({files}{binaries(folder, *[f for f, _ in extra])}):\n\n" + table(
                ["variant", "status", "particle-steps/s", "ε(t) L2 error", "ε peak error", "peak time error",
                 "wall s"], body))


def les_3d():
    return re400("les/tgv3d-re400")


def energy_series(run_dir, *cols):
    p = os.path.join(HERE, run_dir, "energy.csv")
    if not os.path.exists(p):
        return None
    with open(p, newline="") as f:
        return [tuple(float(r[c]) for c in cols) for r in csv.DictReader(f)]


def lagrangian_budget():
    """Each model's invariant over t ≤ 0.5 on the 8×8 field at Re = ∞, CFL 0.25 and 0.125."""
    body = []
    for label, folder in [("plain WCSPH", "none"), ("SPH-ε (ε = 0.5)", "sph_epsilon"),
                          ("SPH-α (ε = 0.5, 6 sweeps)", "sph_alpha"),
                          ("SPH-ε, continuity with v", "sph_epsilon_continuity_momentum")]:
        row = [label]
        for k in range(2):
            run = f"lagrangian/budget-{folder}/run{k:03d}"
            e = energy_series(run, "kinetic_energy", "total_energy", "model_energy")
            if e is None:
                return ""
            drift = max(abs(x[1] - e[0][1]) for x in e) / e[0][1]
            kin = max(abs(x[0] - e[0][0]) for x in e) / e[0][0]
            row += [pct(drift, False), pct(kin, False)]
        mon = run_summary(f"lagrangian/budget-{folder}/run001").get("closure_monitors") or {}
        res = (mon.get("smoothing_residual") or {}).get("max")
        row.append(f"{res:.1e}" if res is not None else "–")
        body.append(row)
    return ("Energy budget of Lagrangian averaging, 8×8 vortices at Re = ∞, 64², t ≤ 0.5, no δ-SPH, "
            "shifting or artificial viscosity (`lagrangian/budget-*/sweep.csv`; drift: largest "
            "|E_tot(t) − E_tot(0)|/E_tot(0) of kinetic (½ m v·v̂ for SPH-ε/α) + EOS energy; kinetic: "
            "the same for the kinetic part alone; SPH-α's largest last-sweep change max|Δv̂|/U):\n\n"
            + table(["scheme", "drift, CFL 0.25", "kinetic, CFL 0.25", "drift, CFL 0.125",
                     "kinetic, CFL 0.125", "SPH-α residual"], body))


def lagrangian_long(folder, what):
    """The long Re 1e5 runs: does SPH-ε inject energy and blow up?"""
    rs = rows(f"{folder}/compare.csv")
    if not rs:
        return ""
    body = []
    for r in rs:
        e = energy_series(os.path.join(folder, run_folder(r["label"])), "t", "kinetic_energy",
                          "kinetic_energy_exact", "compressional_energy", "total_energy")
        end = e[-1]
        drift = max(abs(x[4] - e[0][4]) for x in e) / e[0][4]
        body.append([r["label"], r["status"], f"{end[0]:.1f}", f"{end[1] / e[0][1]:.3f}",
                     f"{end[2] / e[0][2]:.3f}", f"{end[3] / end[4]:.2f}", pct(drift, False)])
    return (f"Long runs, single-mode vortex at Re = 10⁵, 50², to t = 20, {what} "
            f"(`{folder}/compare.csv`; energy-growth stop at 1.25 E(0); E_c the EOS energy, "
            "E_tot kinetic + EOS + model energy):\n\n" + table(
                ["variant", "status", "t reached", "E(t)/E(0)", "exact E(t)/E(0)",
                 "E_c/E_tot at the end", "largest E_tot drift"], body))


def lagrangian():
    parts = [lagrangian_budget(),
             eight_by_eight([("lagrangian/tgv2d-8x8", 64)], "Lagrangian averaging", total=True),
             high_re_2d("lagrangian/tgv2d-re1e4", "lagrangian/tgv2d-re1e5", "Lagrangian averaging"),
             lagrangian_long("lagrangian/tgv2d-re1e5-long", "the case's δ-SPH and shifting on"),
             lagrangian_long("lagrangian/tgv2d-re1e5-long-plain", "without δ-SPH and shifting"),
             re400("lagrangian-3d/re400"), tgv3d("lagrangian-3d/re1600")]
    return "\n\n".join(p for p in parts if p)


def reference_curve(path, tcol, ycol):
    """(t, y) of a reference CSV (comment lines start with #)."""
    with open(os.path.join(ROOT, path)) as f:
        lines = [l for l in f if not l.startswith("#")]
    rs = list(csv.reader(lines))[1:]
    return [(float(r[tcol]), float(r[ycol])) for r in rs]


def interp(curve, t):
    for (t0, y0), (t1, y1) in zip(curve, curve[1:]):
        if t0 <= t <= t1:
            return y0 + (y1 - y0) * (t - t0) / (t1 - t0)
    return None


def msph_start():
    rs = rows("msph-start/sweep.csv")
    if not rs:
        return ""
    ref = reference_curve("reference/tgv3d/pseudospectral_Re400_N128.csv", 0, 2)
    body = []
    for k, r in enumerate(rs):
        p = os.path.join(HERE, "msph-start", f"run{k:03d}", "energy.csv")
        with open(p, newline="") as f:
            e = [(float(x["t"]), float(x["dissipation"]), float(x["compressional_energy"]))
                 for x in csv.DictReader(f)]
        early = max(abs(d - interp(ref, t)) for t, d, _ in e if t <= 2.0)
        body.append([r["label"].replace(" output.snapshots=false", ""), f"{e[0][1]:+.4f}",
                     f"{early:.4f}", f"{e[0][2]:.1e}",
                     f'{num(r, "error_dissipation_l2"):.2f}', pct(num(r, "error_dissipation_peak"))])
    return ("mSPH's start, 3D Taylor–Green Re = 400, 32³ (`msph-start/sweep.csv`; ε_ref(0) = 0.0019, "
            "the default scheme's ε(t) L2 error is in the table above):\n\n" + table(
                ["variant", "ε(0)", "max |ε − ε_ref|, t ≤ 2", "E_c(0)", "ε(t) L2 error, t ≤ 10",
                 "ε peak error"], body))


def early_error(run_dir, ref, t_max=2.0):
    """ε(0) and max |ε − ε_ref| over t ≤ t_max of a run's energy.csv."""
    with open(os.path.join(run_dir, "energy.csv"), newline="") as f:
        e = [(float(x["t"]), float(x["dissipation"])) for x in csv.DictReader(f)]
    return e[0][1], max(abs(d - interp(ref, t)) for t, d in e if t <= t_max and d == d)


def start_glass():
    glass = rows("start-glass/compare.csv")
    lattice = rows("les/tgv3d-re400/compare.csv")
    if not glass or not lattice:
        return ""
    ref = reference_curve("reference/tgv3d/pseudospectral_Re400_N128.csv", 0, 2)
    body = []
    for start, folder, rs in [("lattice, 0.1 Δx", "les/tgv3d-re400", lattice),
                              ("glass: 0.45 Δx, 300 sweeps", "start-glass", glass)]:
        for r in rs:
            if r["label"] not in ("none", "msph"):
                continue
            e0, early = early_error(os.path.join(HERE, folder, run_folder(r["label"])), ref)
            body.append([r["label"], start, f"{e0:+.4f}", f"{early:.4f}",
                         f'{num(r, "error_dissipation_l2"):.2f}', pct(num(r, "error_dissipation_peak")),
                         f'{num(r, "error_dissipation_peak_time"):+.2f}'])
    out = ("Lattice and glass starts, 3D Taylor–Green Re = 400, 32³, t = 10 (`start-glass/compare.csv`, "
           "`les/tgv3d-re400/compare.csv`; ε_ref(0) = 0.0019; both with the exact initial pressure, "
           "msph's masses from the kernel sums):\n\n" + table(
               ["scheme", "start", "ε(0)", "max |ε − ε_ref|, t ≤ 2", "ε(t) L2 error, t ≤ 10",
                "ε peak error", "peak time error"], body))
    vs = rows("start-glass/variants-24/sweep.csv")
    if not vs:
        return out
    body = []
    for k, r in enumerate(vs):
        run = os.path.join(HERE, "start-glass/variants-24", f"run{k:03d}")
        keys = dict(kv.split("=", 1) for kv in r["label"].split()[1:] if "=" in kv)
        relax = run_summary(run).get("relaxation") or {}
        if r["status"] == "complete":
            e0, early = early_error(run, ref, 1.5)
            cells = [f"{e0:+.4f}", f"{early:.4f}"]
        else:
            cells = [r["status"] + f' at step {num(r, "steps"):.0f}', "–"]
        body.append([keys["flow.perturbation"], keys["flow.relax"]] + cells +
                    [f'{relax["residual_before"]:.3f} → {relax["residual_after"]:.4f}' if relax else "–"])
    return out + ("\n\nWhich of the two removes the burst: msph at 24³ to t = 1.5 "
                  "(`start-glass/variants-24/sweep.csv`; the test `a_glass_start_removes_the_lattice_burst`):\n\n"
                  + table(["perturbation (Δx)", "relaxation sweeps", "ε(0)", "max |ε − ε_ref|, t ≤ 1.5",
                           "max |Σ V0∇W| h before → after"], body))


def msph_start_2d():
    base, glass = rows("msph-start-2d/sweep.csv"), rows("msph-start-2d/glass/sweep.csv")
    if not base or not glass:
        return ""
    body = []
    for r, start in [(base[1], "lattice, uniform masses (the old start)"),
                     (base[0], "lattice, masses from the kernel sums"),
                     (glass[0], "glass (0.45 Δx, 300 sweeps), masses from the kernel sums")]:
        body.append([start, pct(num(r, "error_kinetic_energy")), pct(num(r, "error_velocity_l2"), False),
                     pct(num(r, "error_decay_rate"))])
    return ("mSPH's start in 2D, Taylor–Green Re = 100, 50², t = 2 (`msph-start-2d/sweep.csv`, "
            "`msph-start-2d/glass/sweep.csv`):\n\n" + table(
                ["start", "E(2) error", "velocity L2", "decay-rate error"], body))


def eps_l2(run_dir, ref, t_max):
    """tsph's ε(t) L2 error (trapezoid rule over the energy rows) restricted to t ≤ t_max."""
    with open(os.path.join(run_dir, "energy.csv"), newline="") as f:
        pts = [(float(x["t"]), float(x["dissipation"])) for x in csv.DictReader(f)]
    pts = [(t, e, interp(ref, t)) for t, e in pts if t <= t_max + 1e-9 and e == e]
    pts = [p for p in pts if p[2] is not None]
    num = sum(0.5 * (b[0] - a[0]) * ((a[1] - a[2]) ** 2 + (b[1] - b[2]) ** 2) for a, b in zip(pts, pts[1:]))
    den = sum(0.5 * (b[0] - a[0]) * (a[2] ** 2 + b[2] ** 2) for a, b in zip(pts, pts[1:]))
    return (num / den) ** 0.5


def re3000():
    """The review's Figure 2.6 case, Re 3000 at 32³, for the record (no reference): each
    scheme's ε peak and when, and E(10)/E(0)."""
    body = []
    for folder, start in [("re3000/glass", "glass (0.45 Δx, 300 sweeps)"), ("re3000/plain", "lattice, no δ-SPH or shifting")]:
        for r in rows(f"{folder}/compare.csv") or []:
            label = "plain WCSPH" if folder.endswith("plain") else r["label"]
            e = energy_series(f"{folder}/{run_folder(r['label'])}", "t", "kinetic_energy", "dissipation")
            if not e:
                continue
            eps = [(t, d) for t, _, d in e if d == d]
            tp, dp = max(eps, key=lambda p: p[1])
            body.append([label, start, r["status"], f"{dp:.4f}", f"{tp:.1f}", f"{e[-1][1] / e[0][1]:.3f}",
                         f"{e[-1][0]:.1f}", sci(num(r, "particle_steps_per_s"))])
    if not body:
        return ""
    return ("3D Taylor–Green, Re = 3000, 32³, to t = 10, for the record (the review's Figure 2.6; no reference "
            "exists in this repository, so no error is given; `re3000/*/compare.csv`; these runs shared the machine "
            "at low priority, so their throughputs are not cost figures):\n\n" + table(
                ["scheme", "start", "status", "max ε", "at t", "E(end)/E(0)", "end t", "particle-steps/s"], body))


def re400_64_early():
    """Both 64³ runs: the start burst (max |ε − ε_ref| over t ≤ 2) and ε(t) L2 over the span the
    msph run reached (all of it once complete: then it reproduces summary.json's figure)."""
    s = run_summary("re400-64/msph-glass/msph")
    if not s:
        return ""
    reached = s["t_end"]
    ref = reference_curve("reference/tgv3d/pseudospectral_Re400_N128.csv", 0, 2)
    ref_e = reference_curve("reference/tgv3d/pseudospectral_Re400_N128.csv", 0, 1)
    body = []
    runs = [("none (lattice start)", "re400-64/none/none"), ("msph (glass start)", "re400-64/msph-glass/msph"),
            ("plain WCSPH (lattice start)", "re400-64/plain/none"), ("sps (lattice start)", "re400-64/sps/sps")]
    for label, d in runs:
        d = os.path.join(HERE, d)
        if not os.path.exists(os.path.join(d, "energy.csv")):
            continue
        e0, early = early_error(d, ref)
        with open(os.path.join(d, "energy.csv"), newline="") as f:
            e = [(float(x["t"]), float(x["dissipation"])) for x in csv.DictReader(f)]
        tb, eb = max(((t, x) for t, x in e if t <= 1.0 and x == x), key=lambda p: p[1])
        burst = f"{eb:.4f} at t = {tb:.1f} ({eb / interp(ref, tb):.1f}× ε_ref)"
        body.append([label, f"{early:.4f}", burst, f"{eps_l2(d, ref, reached):.3f}",
                     f"{energy_ratio(d):.2f}"])
    body.append(["reference (N = 128)", "–", "–", "–", f"{interp(ref_e, reached) / ref_e[0][1]:.2f}"])
    how = ("complete" if s.get("status") == "complete" and not s.get("restarted_from") else
           f"completed from its checkpoint at t = {s['restarted_from']['t']:.2f}" if s.get("status") == "complete"
           else f"{s['status']} at t = {reached:.2f}")
    return (f"3D Taylor–Green, Re = 400, 64³, the start and the whole run (msph's run {how}, "
            f"`re400-64/msph-glass/msph/summary.json`; ε(t) L2 integrated here over t ≤ {reached:.2f}):\n\n" + table(
                ["scheme", "max |ε − ε_ref|, t ≤ 2", "max ε, t ≤ 1", f"ε(t) L2 error, t ≤ {reached:.2f}",
                 f"E({reached:.0f})/E(0)"], body))


def host(m):
    """A machine description (`tsph bench`'s, a summary's `machine`, the peer script's): the CPU
    name, and where recorded its family/model numbers and vector extensions, since the hosts
    differ from day to day under one name."""
    if not m:
        return "host not recorded"
    extra = []
    if m.get("cpu_family") is not None:
        extra.append(f"family {m['cpu_family']}, model {m.get('cpu_model')}")
    ext = m.get("vector_extensions") or ""
    if ext:
        extra.append("AVX-512" if "avx512f" in ext.split() else "AVX2, no AVX-512")
    return m.get("cpu", "unknown") + (f" ({'; '.join(extra)})" if extra else "")


def bench():
    p = os.path.join(HERE, "bench/bench.json")
    if not os.path.exists(p):
        return ""
    b = json.load(open(p))
    m = b["machine"]
    body = []
    ranged = all(r.get("round_rates") for r in b["rows"])
    for r in b["rows"]:
        c = r.get("ns_per_pair")
        cost = ([f'{c["neighbours"]:.1f}', f'{c["derived"]:.1f}', f'{c["forces"]:.1f}'] if c
                else ["–", "–", "–"])
        geometry = layout(r)
        spread = round_range(r) if ranged else []
        body.append([r["case"], str(r["threads"]), str(r["particles"]), sci(r["particle_steps_per_second"])]
                    + spread + [sci(r["pair_interactions_per_second"]), f'{r["neighbours_per_particle"]:.1f}',
                                geometry] + cost + [f'{r.get("bytes_per_particle", float("nan")):.0f}'])
    return (f"Throughput (`bench/bench.json`: `tsph bench --repeat {b['repeat']} --scale {b['scale']:g}`, median of "
            f"{b['repeat']} timings{rounds(b)}; {host(m)}, {m['logical_cpus']} logical CPUs, tsph "
            f"{m['git_commit']}; \"plain\": WCSPH with one pair pass per step, \"default case\": the shipped "
            "cases' δ-SPH + shifting, two passes; ns per listed pair and step, wall time of all threads; "
            "B/particle: what the state's arrays hold, `Sim::array_bytes`):\n\n" + table(
                ["case", "threads", "particles", "particle-steps/s"]
                + (["rounds' lowest–highest"] if ranged else []) + ["pair interactions/s",
                 "neighbours/particle (incl. skin)", "pair geometry", "ns/pair: list + geometry",
                 "ns/pair: derived", "ns/pair: forces", "B/particle"], body))


def roofline():
    """Each pass of the default scheme against this machine's roofline (`tsph bench`)."""
    p = os.path.join(HERE, "bench/bench.json")
    if not os.path.exists(p):
        return ""
    doc = json.load(open(p))
    rl = doc.get("roofline")
    if not rl:
        return ""
    m = {**rl["machine"], "simd": doc.get("machine", {}).get("simd", "")}
    body = []
    for c in rl["cases"]:
        for q in c["passes"]:
            md = q["model"]
            body.append([c["case"], q["pass"], f'{md["bytes"]:.1f}', f'{md["flops"]:.1f}', f'{md["divsqrt"]:.2f}',
                         f'{q["memory_ns"]:.2f}', f'{q["compute_ns"]:.2f}', q["bound"],
                         f'{q["measured_ns"]:.2f}', f'{q["ratio"]:.1f}×', f'{q["scalar_limit_ns"]:.2f}',
                         f'{q["scalar_ratio"]:.2f}×'])
    passes = [(c["case"], q) for c in rl["cases"] for q in c["passes"]]
    far_case, far = max(passes, key=lambda cq: cq[1]["ratio"])
    near_case, near = min(passes, key=lambda cq: cq[1]["ratio"])
    lanes = m.get("lanes", 2)
    # Files before 2026-12-24's roofline fix timed four AVX2 registers, latency-bound.
    wide = m.get("flops_avx512", 0)
    eight = str(m.get("simd", "")).endswith("+lanes8")
    use = ("the 3D force loop's rate, which runs eight lanes (its compute limit below)" if eight
           else "which the passes do not use")
    avx512 = (f"; in AVX-512's eight lanes, {use}, {wide / 1e9:.1f} Gflop/s" if wide else "")
    chains = "fourteen registers per thread" if "flops_avx512" in m else "sixteen f64 chains per thread"
    return ("Roofline (`bench/bench.json`, `roofline`; measured by `tsph bench` on 2 threads: triad "
            f"{m['bandwidth_small'] / 1e9:.0f} / {m['bandwidth_medium'] / 1e9:.0f} / "
            f"{m['bandwidth_large'] / 1e9:.0f} GB/s with 1 MiB / 64 MiB / 1.5 GiB of arrays; "
            f"{m['flops'] / 1e9:.1f} Gflop/s of independent multiply–adds ({chains}) in {lanes:.0f}-lane "
            f"packed code, the instruction set the pair passes ran with ({'AVX2' if lanes == 4 else 'SSE2'}, "
            f"picked at run time){avx512}; {m['divsqrt'] / 1e9:.2f}·10⁹ square roots or divisions/s in the same; "
            "per listed pair, the operations counted in `host/src/roofline.rs`; memory at the bandwidth matching "
            "the pass's working set; the geometry pass without the amortised list build; the scalar limit takes "
            "the flops at 1/lanes of the packed rate). Against the packed limit, furthest: "
            f"{far['pass']} on {far_case}, {far['ratio']:.1f}×; closest: {near['pass']} on {near_case}, "
            f"{near['ratio']:.1f}×.\n\n" + table(
                ["case", "pass", "B/pair", "flop/pair", "√ or ÷/pair", "memory limit ns", "compute limit ns",
                 "bound", "measured ns", "measured ÷ limit", "scalar limit ns", "measured ÷ scalar limit"], body))


def round_range(r):
    """A bench row's rounds, lowest–highest particle-steps/s (`round_rates`, in files since
    2026-12-24 afternoon): the host's scatter beside the median, as a one-cell list."""
    return [f'{sci(min(r["round_rates"]))}–{sci(max(r["round_rates"]))}']


def layout(r):
    """A bench row's pair-geometry layout (`geometry`; older files: `stored_geometry` only)."""
    return r.get("geometry") or ("stored" if r.get("stored_geometry", True) else "computed")


def scaling_rows(b):
    """A scaling bench file's rows: particle-steps/s and ns per particle-step against N."""
    body, first = [], {}
    ranged = all(r.get("round_rates") for r in b["rows"])
    # Files since 2026-12-24 evening time whole rebuild intervals and count their rebuilds.
    cycles = all("rebuilds" in r for r in b["rows"])
    for r in b["rows"]:
        dim = r["case"][:5]
        ns = 1e9 / r["particle_steps_per_second"]
        first.setdefault(dim, ns)
        spread = round_range(r) if ranged else []
        steps = [f'{r["steps"]} ({r["rebuilds"]})'] if cycles else []
        body.append([r["case"], str(r["particles"])] + steps + [sci(r["particle_steps_per_second"])] + spread
                    + [f"{ns:.0f}", f"{ns / first[dim]:.2f}", layout(r), f'{r["bytes_per_particle"]:.0f}'])
    return table(["case", "particles"] + (["steps timed (list rebuilds)"] if cycles else []) + ["particle-steps/s"]
                 + (["rounds' lowest–highest"] if ranged else [])
                 + ["ns per particle-step", "÷ smallest", "pair geometry", "B/particle"], body)


def ab():
    """benchmarks/ab.sh's tables: this tsph against an earlier revision, and against itself built
    for x86-64-v3, timed in turns."""
    out = []
    for folder, lead in (("ab", "Against the revision before the 2026-12-20 changes (`bench/ab/ab.md`, "
                                "written by `benchmarks/ab.sh 494706b`, make.sh step `bench-ab`"),
                         ("ab-v3", "The same revision built for x86-64-v3 against the portable build, whose "
                                   "pair passes pick their AVX2 copies at run time "
                                   "(`bench/ab-v3/ab.md`, make.sh step `bench-ab-v3`, which first checks that "
                                   "both give the same bits: `bench/ab-v3/same_bits.txt`")):
        p = os.path.join(HERE, f"bench/{folder}/ab.md")
        if os.path.exists(p):
            d = json.load(open(os.path.join(HERE, f"bench/{folder}/ab.json")))
            out.append(lead + "; ns per listed pair base → new):\n\n" + open(p).read().strip()
                       + "\n\n" + ab_summary(d["rows"]))
    return "\n\n".join(out)


def aim_64():
    """What issue 13's 64³-in-15-minutes aim asks, from the 64³ default run's steps and the
    bench's 32³ rate (2 threads)."""
    run, p = "re400-64/none/none", os.path.join(HERE, "bench/bench.json")
    sm = run_summary(run)
    if not sm.get("steps") or not os.path.exists(p):
        return ""
    rate = [r["particle_steps_per_second"] for r in json.load(open(p))["rows"]
            if r["case"] == "tgv3d 32^3 default case" and r["threads"] == 2]
    if not rate:
        return ""
    work = sm["steps"] * sm["particles"]
    text = (f"The 64³ default run (`{run}/summary.json`) took {sm['steps']} steps of "
            f"{sm['particles']} particles, {sci(work)} particle-steps: {work / rate[0] / 60:.0f} min "
            f"at the bench's 32³ default-case rate ({sci(rate[0])}, 2 threads, `bench/bench.json`); "
            f"15 min would take {sci(work / 900)} particle-steps/s.")
    m = run_summary("tgv3d-64/none")
    if m.get("steps") and m.get("status") == "complete":
        w = m["steps"] * m["particles"]
        text += (f" Measured: the Re 1600 default case at 64³ to t = {m['t_end']:g} "
                 f"(`tgv3d-64/none/summary.json`, {m['threads']} threads, {host(m.get('machine'))}) took {m['steps']} steps in "
                 f"{m['wall_seconds'] / 60:.0f} min of wall, {sci(w / m['wall_seconds'])} particle-steps/s.")
        ps = m["phase_seconds"]
        text += (f" Its force loop took {ps['forces']:.0f} s and the `neighbours` phase (list builds "
                 f"and geometry pass) {ps['neighbours']:.0f} s, of which list builds {ps['list_build']:.0f} s "
                 f"(binary {m['machine']['git_commit']}); 15 min needs {m['wall_seconds'] / 900:.2f}× "
                 f"more. `dissipation_l2` {m['errors']['dissipation_l2']:.8f}.")
    return text


def turns(d):
    """The builds or settings of `bench/<d>/modes.json` timed in turns: per case the second
    setting's wall over the first's, round by round (median, range), and the force loop's
    medians; as modes.md's table."""
    p = os.path.join(HERE, "bench", d, "modes.json")
    if not os.path.exists(p):
        return ""
    parts, names = [], []
    for c in json.load(open(p))["cases"]:
        names = list(c["modes"])
        base, new = c["modes"][names[0]], c["modes"][names[1]]
        r = sorted(n["wall"] / b["wall"] for b, n in zip(base, new))
        f0, f1 = (statistics.median(x["forces"] for x in v) for v in (base, new))
        same = "the same bits" if c.get("same_bits") else f"E(t) within {c.get('energy_gap', 0):.0e}"
        parts.append(f"{c['case']} {statistics.median(r):.2f}× ({r[0]:.2f}–{r[-1]:.2f}×; force "
                     f"loop {f0:.2f} → {f1:.2f} s; {same})")
    return (f"\n\n`bench/{d}/modes.json`, {names[1]} against {names[0]} in turns, wall round by "
            f"round, median (range): " + "; ".join(parts) + ".")


def ab_summary(rows):
    """The A/B table's ratios over groups of rows, and the spread of the base's own rounds."""
    def span(rs, key):
        v = [r[key] for r in rs]
        return f"{min(v):.2f}–{max(v):.2f}×"
    groups = [("the 2D rows", [r for r in rows if r["dimension"] == 2]),
              ("the 3D rows", [r for r in rows if r["dimension"] == 3]),
              ("the rows with stored geometry", [r for r in rows if layout(r) == "stored"]),
              ("the rows with indexed geometry", [r for r in rows if layout(r) == "indexed"]),
              ("the rows with indices-only geometry", [r for r in rows if layout(r) == "indices"]),
              ("the rows with computed geometry", [r for r in rows if layout(r) == "computed"])]
    parts = [f"{name} {span(rs, 'ratio')} by the medians and {span(rs, 'best_ratio')} by the best rounds"
             for name, rs in groups if rs]
    wide = max(rows, key=lambda r: max(r["base_sps_rounds"]) / min(r["base_sps_rounds"]))
    lo, hi = min(wide["base_sps_rounds"]), max(wide["base_sps_rounds"])
    return ("New ÷ base over " + "; ".join(parts) + ". The base binary's own rounds spread most on "
            f"{wide['case']}, {wide['threads']} thread(s): {sci(lo)} to {sci(hi)} particle-steps/s "
            f"({hi / lo:.2f}×).")


def rounds(b):
    """How a bench file's repeats ran: in rounds over all its configurations (since
    2026-12-24), or each configuration's back to back (older files)."""
    return (", in rounds that time each configuration once" if b.get("rounds")
            else ", each configuration's timings back to back")


def measured_1e7(estimate):
    """The 3D default case at 215³ (make.sh step tgv3d-215): what it needed and cost, beside
    `estimate` (GB computed at 10⁷, scaled from the 10⁶ bench row; None if none)."""
    d = run_summary("tgv3d-215")
    if not d.get("phase_seconds"):
        return ""
    ps, n, steps = d["phase_seconds"], d["particles"], d["steps"]
    evals = steps + 1  # the start's evaluation and one per step (kick-drift-kick)
    per = lambda k: ps[k] / evals
    ns = lambda k: 1e9 * per(k) / d["pairs_per_step"]
    gib = 24 * 2**30
    indices = 5 * d["pairs_per_step"] + 8 * n
    return (f"\n\nMeasured at that size (`tgv3d-215/summary.json`, make.sh step `tgv3d-215`: the "
            f"default case at {round(n ** (1 / 3))}³ = {sci(n)} particles, {steps} steps, "
            f"{d['threads']} threads, binary {d['machine']['git_commit']}): peak RSS "
            f"{d['peak_rss_bytes'] / 1e9:.1f} GB, {d['peak_rss_bytes_per_particle']:.0f} B/particle"
            + (f" ({d['peak_rss_bytes'] / 1e9 * 1e7 / n / estimate:.1f}× the estimate above, which "
               f"scales the 10⁶ row's array lengths; the difference is not traced)"
               if estimate else "")
            + ", "
            f"{(gib - d['peak_rss_bytes']) / 1e9:.1f} GB under this machine's 24 GiB, the geometry "
            f"{d['pair_geometry']} (an indices-only list of its {sci(d['pairs_per_step'])} listed pairs, "
            f"5 B each and 8 B of row bounds per particle, would add {indices / 1e9:.1f} GB: "
            f"{(d['peak_rss_bytes'] + indices) / 1e9:.1f} GB in all). {d['neighbour_rebuilds']} list build: {ps['list_build']:.1f} s; "
            f"per evaluation {per('derived_fields'):.1f} s of derived pass and {per('forces'):.1f} s "
            f"of force loop, {ns('derived_fields'):.1f} and {ns('forces'):.1f} ns per listed pair "
            f"(the skin included: no active list is kept). Wall {d['wall_seconds']:.0f} s, "
            f"{sci(d['particle_steps_per_second'])} particle-steps/s over so few steps.")


def scaling():
    p = os.path.join(HERE, "bench/scaling.json")
    if not os.path.exists(p):
        return ""
    b = json.load(open(p))
    text = ("Cost per particle-step against N (`bench/scaling.json`: `tsph bench --scaling --repeat "
            f"{b['repeat']}`, plain WCSPH, 2 threads, median of {b['repeat']}{rounds(b)}):\n\n" + scaling_rows(b))
    q = os.path.join(HERE, "bench/scaling-delta_les.json")
    closure = ""
    if os.path.exists(q):
        c = json.load(open(q))
        host = "" if c["machine"] == b["machine"] else \
            f", on {c['machine']['cpu']} with tsph {c['machine']['git_commit']}, not the run of the other bench files"
        closure = ("\n\nThe same with a closure (`bench/scaling-delta_les.json`: `tsph bench --scaling "
                 f"--repeat {c['repeat']} --closure {c['closure']}`, plain WCSPH + δ-LES-SPH, 2 threads, "
                 f"median of {c['repeat']}{rounds(c)}"
                 f"{host}):\n\n" + scaling_rows(c))
    big = [r for r in b["rows"] if r["case"].startswith("tgv3d") and r["particles"] >= 10**6]
    p3 = os.path.join(HERE, "bench/bench.json")
    d3 = [r for r in json.load(open(p3))["rows"] if r["case"] == "tgv3d 32^3 default case"] \
        if os.path.exists(p3) else []
    # Sim::array_bytes counts the active list's arrays by length: an indexed list holds 21 B
    # per listed pair (F, W, j, image code) and 8 B of row bounds per particle, an indices-only
    # one 5 B (j, image code) and the bounds, a stored one 52 B per listed pair (x_ij, r, W, F,
    # j) and the same bounds, a computed run neither.
    per_pair = {"indexed": 21, "indices": 5}
    estimate = None
    if big and d3 and layout(big[-1]) in per_pair:
        r = big[-1]
        nb, kind = r["neighbours_per_particle"], layout(big[-1])
        pp = per_pair[kind]
        computed = r["bytes_per_particle"] - pp * nb - 8
        name = "indexed" if kind == "indexed" else "indices-only"
        estimate = 1e7 * computed / 1e9
        text += (f"\n\nA 10⁷-particle 3D case: under `auto` the geometry is computed there (an "
                 f"{name} list would pass 4 GiB). The 10⁶ plain row's {r['bytes_per_particle']:.0f} "
                 f"B/particle less its {name} list ({nb:.1f} listed pairs × {pp} B + 8 B of row bounds) "
                 f"leave {computed:.0f} B/particle: {1e7 * computed / 1e9:.0f} GB at 10⁷ computed, "
                 f"{1e7 * r['bytes_per_particle'] / 1e9:.0f} GB {name} and "
                 f"{1e7 * (computed + 52 * nb + 8) / 1e9:.0f} GB stored (the 32³ default case, "
                 f"{layout(d3[0])}: {d3[0]['bytes_per_particle']:.0f} B/particle, `bench/bench.json`).")
    elif big and d3 and layout(big[-1]) == "computed":
        r = big[-1]
        nb, computed = r["neighbours_per_particle"], r["bytes_per_particle"]
        estimate = 1e7 * computed / 1e9
        gb = lambda pp: f"{1e7 * (computed + pp * nb + 8) / 1e9:.0f} GB"
        text += (f"\n\nA 10⁷-particle 3D case: the 10⁶ plain row computes its geometry, "
                 f"{computed:.0f} B/particle, {estimate:.0f} GB at 10⁷; its {nb:.1f} listed pairs per "
                 f"particle would make it {gb(5)} with the indices-only list (5 B per listed pair and "
                 f"8 B of row bounds), {gb(21)} indexed and {gb(52)} stored (the 32³ default case, "
                 f"{layout(d3[0])}: {d3[0]['bytes_per_particle']:.0f} B/particle, `bench/bench.json`).")
    elif big and d3:
        text += (f"\n\nAt these bytes per particle a 10⁷-particle 3D case holds "
                 f"{1e7 * big[-1]['bytes_per_particle'] / 1e9:.0f} GB with the geometry {layout(big[-1])} "
                 f"and {1e7 * d3[0]['bytes_per_particle'] / 1e9:.0f} GB {layout(d3[0])} (the 32³ "
                 f"default case's {d3[0]['bytes_per_particle']:.0f} B/particle, `bench/bench.json`).")
    text += measured_1e7(estimate)
    for d in ("turns-64ab617", "turns-c3bc9ef", "plain-layouts"):
        text += turns(d)
    text += closure
    cost = []
    for run in ("re400-64/sps/sps", "les-8x8-256/msph"):
        sm = run_summary(run)
        if sm.get("phase_seconds"):
            cost.append(f"`{run}` spent {sm['phase_seconds'].get('closure_pre', 0):.0f} s of its "
                        f"{sm['wall_seconds']:.0f} in `closure_pre`")
    if closure and cost:
        text += ("\n\nRuns made before the chunk driver's fix (2026-12-18), from their summaries: "
                 + " and ".join(cost) + ".")
    q = os.path.join(HERE, "bench/boundary.json")
    if os.path.exists(q):
        d = json.load(open(q))
        c, w = d["closure_phase_seconds"], d["wall_seconds"]
        text += (f"\n\nThe plugin boundary (`bench/boundary.json`: `cargo bench -p tsph-tests --bench boundary`, "
                 f"eddy_viscosity on {d['case']}, median of {d['repeat']}): the closure's phases took "
                 f"{c['plugin']:.3f} s from the `.so` and {c['linked']:.3f} s linked in-process "
                 f"({c['ratio']:.3f}×); whole runs {w['plugin']:.2f} s and {w['linked']:.2f} s ({w['ratio']:.3f}×).")
    return text


def label_keys(r):
    """A sweep row's `key=value` settings, from its label."""
    return dict(x.split("=", 1) for x in r["label"].split() if "=" in x)


def aims():
    """Issue 13's throughput, scaling and boundary aims against the bench files as they stand
    (`bench/bench.json`, `bench/scaling.json`, `bench/scaling-delta_les.json`,
    `bench/boundary.json`), so that the prose need not copy their figures."""
    p = os.path.join(HERE, "bench/bench.json")
    if not os.path.exists(p):
        return ""
    b = json.load(open(p))
    row = {r["case"]: r for r in b["rows"] if r["threads"] == 2}
    met = lambda ok: "met" if ok else "not met"
    parts = []
    for case, aim in (("tgv2d 50^2 default case", 3.0e6), ("tgv3d 32^3 default case", 1.0e6)):
        r = row.get(case)
        if r:
            rates = r.get("round_rates") or [r["particle_steps_per_second"]]
            parts.append(f"{case} {sci(r['particle_steps_per_second'])} by the median against {sci(aim)}: "
                         f"{met(r['particle_steps_per_second'] >= aim)} (rounds {sci(min(rates))}–{sci(max(rates))})")
    text = (f"Issue 13's aims in the bench of {b['machine']['git_commit']} (2 threads): " + "; ".join(parts) + ".")
    for name, what in (("scaling.json", "plain WCSPH"), ("scaling-delta_les.json", "with δ-LES-SPH")):
        q = os.path.join(HERE, "bench", name)
        if not os.path.exists(q):
            continue
        first, worst = {}, {}
        for r in json.load(open(q))["rows"]:
            dim, ns = r["case"][:5], 1 / r["particle_steps_per_second"]
            first.setdefault(dim, ns)
            worst[dim] = max(worst.get(dim, 0.0), abs(ns / first[dim] - 1))
        text += (f" Cost per particle-step {what} from 10⁴ to 10⁶ particles (`bench/{name}`): at most "
                 + " and ".join(f"{100 * w:.0f} % ({d})" for d, w in worst.items())
                 + f" from the 10⁴ point's, the 15 % aim {met(max(worst.values()) <= 0.15)}.")
    q = os.path.join(HERE, "bench/boundary.json")
    if os.path.exists(q):
        c = json.load(open(q))
        ratio = c["closure_phase_seconds"]["ratio"]
        text += (f" The plugin boundary (`bench/boundary.json`): the closure's phases {ratio:.2f}× the same "
                 f"closure linked in-process, the 1.05× aim {met(ratio <= 1.05)} in this run.")
    return text


def geometry():
    """Stored against computed pair geometry (same bits): what sets the `auto` rule."""
    body = []
    for case, what in (("tgv2d", "2D default"), ("tgv2d-plain", "2D plain"),
                       ("tgv3d", "3D default"), ("tgv3d-plain", "3D plain")):
        rs = rows(f"geometry/{case}/sweep.csv")
        if not rs:
            return ""
        by = {}
        for r in rs:
            kv = label_keys(r)
            by.setdefault(kv["resolution"], {})[kv["sph.pair_geometry"]] = num(r, "particle_steps_per_s")
        for res, v in by.items():
            au, st, co = v.get("auto"), v.get("stored"), v.get("computed")
            body.append([what, res, sci(au), sci(st), sci(co), f"{co / st:.2f}" if st and co else "–"])
    return ("Pair geometry stored or computed per pass (`geometry/*/sweep.csv`, short runs, 2 threads; the "
            "results are the same bits; `auto` stores the geometry, or without the AVX2 lanes computes it "
            "for plain WCSPH above 32 MiB; indexed, in 3D, with the derived fields fused into its pass, "
            "see below; a binary of 2026-12-16): "
            "particle-steps/s\n\n" + table(
                ["case", "resolution", "auto", "stored", "computed", "computed ÷ stored"], body))


def geometry_2d_lanes():
    """Stored against computed in 2D with the AVX2 force lanes: why `auto` stores there."""
    body = []
    for sub in ("small", "1000"):
        rs = rows(f"geometry-2d-lanes/{sub}/sweep.csv")
        if not rs:
            return ""
        by = {}
        for r in rs:
            kv = label_keys(r)
            by.setdefault(kv["resolution"], {}).setdefault(kv["sph.pair_geometry"], []).append(
                num(r, "particle_steps_per_s"))
        for res, v in by.items():
            span = lambda xs: f"{sci(min(xs))} – {sci(max(xs))}"
            st, co = statistics.median(v["stored"]), statistics.median(v["computed"])
            body.append([f"{res}²", span(v["auto"]), span(v["stored"]), span(v["computed"]),
                         f"{st / co:.2f}"])
    return ("The table above is of a binary without the 2D force lanes, which read a stored list only. "
            "With them (`geometry-2d-lanes/*/sweep.csv`, make.sh step `geometry-2d-lanes`: plain WCSPH, "
            "two runs per setting, 2 threads), storing is the faster at every size from 200² to 1000², so "
            "`auto` stored in 2D with the lanes whatever the passes, up to 4 GiB; since 16d7dab plain "
            "WCSPH past 32 MiB of stored list takes the indices-only list instead, with the 2D force lanes "
            "over it (not in these sweeps, of an older binary; the scaling table's 10⁵ and 10⁶ rows): "
            "particle-steps/s, lowest – highest run\n\n" + table(
                ["2D plain", "auto", "stored", "computed", "stored ÷ computed (medians)"], body))


def layouts():
    """The pair-geometry layouts timed in turns on one binary (benchmarks/modes.py): what sets
    `auto` to indexed in 3D, and to indices with the quintic."""
    body, runs = [], []
    for d in ("indexed", "indexed-32", "indexed-48", "indexed-64", "indices", "indices-64"):
        p = os.path.join(HERE, "bench", d, "modes.json")
        if not os.path.exists(p):
            continue
        doc = json.load(open(p))
        runs.append(f"`bench/{d}/`: {doc['rounds']} rounds")
        for c in doc["cases"]:
            first = next(iter(c["modes"].values()))
            for m, rs in c["modes"].items():
                walls = [x["wall"] for x in rs]
                ratio = [x["wall"] / f["wall"] for x, f in zip(rs, first)]
                body.append([c["case"], f"`{d}`", m, f"{min(walls):.2f} / {statistics.median(walls):.2f}",
                             f"{statistics.median(ratio):.2f} ({min(ratio):.2f}–{max(ratio):.2f})",
                             f"{max(x['rss'] or 0 for x in rs) / 1e6:.0f}",
                             "yes" if c["same_bits"] else "NO"])
    if not body:
        return ""
    return ("Pair-geometry layouts timed in turns on one binary (`benchmarks/modes.py`, make.sh step "
            "`bench-geometry`, `bench/indices*/` step `bench-indices`; " + ", ".join(runs) + "; `tsph run` to the case's t_end, 2 threads; the "
            "ratio is each round's wall time over the first setting's in that round):\n\n" + table(
                ["case", "run", "setting", "wall s best / median", "÷ first setting, median (range)",
                 "peak RSS MB", "same bits"], body))


def kernels():
    """Kernel and h/Δx against speed and accuracy (`kernels/2d`, `kernels/3d`: tsph sweep)."""
    out = []
    for dim, title, keys in (
            ("2d", "2D Taylor–Green, Re 100, 50², t = 2 (the default case)",
             ["error_kinetic_energy", "error_velocity_l2"]),
            ("3d", "3D Taylor–Green, Re 400, 24³, t = 10, against the pseudo-spectral ε(t)",
             ["error_dissipation_l2", "error_dissipation_peak"])):
        rs = rows(f"kernels/{dim}/sweep.csv")
        if not rs:
            continue
        base = None
        body = []
        for idx, r in enumerate(rs):
            kv = label_keys(r)
            s = run_summary(f"kernels/{dim}/run{idx:03d}")
            pps = num(r, "particle_steps_per_s")
            if kv["sph.kernel"] == "quintic" and float(kv["sph.h_over_dx"]) == 1.0:
                base = pps
            pairs = s["pairs_per_step"] / s["particles"] if s.get("particles") else None
            body.append([kv["sph.kernel"], kv["sph.h_over_dx"], f"{pairs:.1f}" if pairs else "–",
                         f"{num(r, 'steps'):.0f}", r["status"], sci(pps), pps] + [pct(num(r, k)) for k in keys])
        for row in body:
            row[6] = f"{row[6] / base:.2f}" if base and row[6] else "–"
        out.append(title + f" (`kernels/{dim}/sweep.csv`):\n\n" + table(
            ["kernel", "h/Δx", "listed pairs per particle", "steps", "status", "particle-steps/s",
             "÷ quintic, h = Δx"] + [k.replace("error_", "") for k in keys], body))
    return "\n\n".join(out)


def kernels_wc2():
    """Wendland C2 against h/Δx with one setting changed at a time (`kernels/wc2/*`: tsph sweep)."""
    body, hs = [], ["1.0", "1.2", "1.3", "1.5"]
    for what in ("shifting", "delta_sph", "cfl", "resolution", "glass", "c0", "background_pressure",
                 "summation"):
        rs = rows(f"kernels/wc2/{what}/sweep.csv")
        if not rs:
            return ""
        by = {}
        for idx, r in enumerate(rs):
            kv = label_keys(r)
            h = kv.pop("sph.h_over_dx")
            for k in ("sph.kernel", "output.snapshots"):
                kv.pop(k, None)
            es = energy_series(f"kernels/wc2/{what}/run{idx:03d}", "kinetic_energy", "compressional_energy")
            ce = es[-1][1] / es[0][0] if es else None
            cell = f'{pct(num(r, "error_kinetic_energy"))} ({pct(ce, False)})' if r["status"] == "complete" else r["status"]
            by.setdefault(" ".join(f"{k}={v}" for k, v in kv.items()), {})[h] = cell
        body += [[v] + [c.get(h, "–") for h in hs] for v, c in by.items()]
    return ("Wendland C2 on the default 2D case (Re 100, 50², t = 2), one setting changed at a time "
            "(`kernels/wc2/*/sweep.csv`): E(2)/E_exact − 1, and in brackets the EOS (compressional) "
            "energy at t = 2 over E(0) (from each run's energy.csv)\n\n" + table(
                ["setting"] + [f"h = {h}Δx" for h in hs], body))


def fusion():
    """The derived fields fused into the geometry pass or not (same bits): sets `fuse_derived = auto`."""
    body = []
    for case, what in (("fusion-2d", "2D default"), ("fusion-3d", "3D default")):
        rs = rows(f"geometry/{case}/sweep.csv")
        if not rs:
            return ""
        by = {}
        for r in rs:
            kv = label_keys(r)
            by.setdefault(kv["resolution"], {}).setdefault(kv["sph.fuse_derived"], []).append(
                num(r, "particle_steps_per_s"))
        for res, v in by.items():
            med = {k: sorted(x)[len(x) // 2] for k, x in v.items()}
            body.append([what, res, sci(med["off"]), sci(med["on"]), f'{med["on"] / med["off"]:.2f}',
                         " ".join(f"{x / 1e6:.2f}" for x in v["off"]) + " / " +
                         " ".join(f"{x / 1e6:.2f}" for x in v["on"])])
    return ("Derived fields fused into the geometry pass (`geometry/fusion-*/sweep.csv`, three seeds of the "
            "start perturbation each, median particle-steps/s, 2 threads; same bits; `fuse_derived = auto` fuses "
            "in 3D)\n\n" + table(
                ["case", "resolution", "separate", "fused", "fused ÷ separate", "runs (10⁶): separate / fused"],
                body))


def peer():
    p = os.path.join(HERE, "peer/peer.json")
    if not os.path.exists(p):
        return ""
    d = json.load(open(p))
    body = []
    for r in d["rows"]:
        ratio = f'{r["tsph_speed_ratio"]:.1f}×' if "tsph_speed_ratio" in r else "–"
        rounds = r.get("seconds_rounds", [r["seconds"]])
        body.append([r["code"], r["scheme"], str(r["threads"]), str(r["steps"]), f'{r["seconds"]:.1f}',
                     f"{min(rounds):.1f}–{max(rounds):.1f}", sci(r["particle_steps_per_second"]), ratio,
                     pct(r["kinetic_energy_error"]), pct(r["decay_rate_error"])])
    n = d.get("rounds", 1)
    how = (f"{n} rounds, each running every scheme and then tsph, each code's median wall time"
           if n > 1 else "one run each")
    by_round = [f"{r['scheme']} " + ", ".join(f"{x:.1f}×" for x in r["tsph_speed_ratio_rounds"])
                for r in d["rows"] if len(r.get("tsph_speed_ratio_rounds", [])) > 1]
    after = ("\n\ntsph's speed over each scheme's, round by round: " + "; ".join(by_round) + "."
             if by_round else "")
    return (f"tsph beside PySPH 1.0b2 on the same 2D Taylor–Green case, run in one go by "
            f"`benchmarks/pysph/run.sh` (`peer/peer.json`; {d['case']}; {host(d['machine'])}, "
            f"{d['machine']['logical_cpus']} logical CPUs; {how}):\n\n" + table(
                ["code", "scheme", "threads", "steps", "wall s", "fastest–slowest s", "particle-steps/s",
                 "tsph ÷ this", "E(t_f) error", "decay-rate error"], body) + after)


def bench_closures():
    names = ["sps", "delta_les", "sph_epsilon", "sph_alpha"]
    runs = {}
    for c in ["none"] + names:
        p = os.path.join(HERE, f"bench/closure-{c}.json")
        if not os.path.exists(p):
            return ""
        runs[c] = {(r["case"], r["threads"]): r for r in json.load(open(p))["rows"]}
    body = []
    for key, r0 in runs["none"].items():
        row = [key[0], str(key[1]), sci(r0["particle_steps_per_second"])]
        for c in names:
            r = runs[c].get(key)
            row.append("–" if r is None else
                       f'{r0["particle_steps_per_second"] / r["particle_steps_per_second"]:.2f}×')
        body.append(row)
    key = ("tgv2d 50^2 default case", 2)
    per_pair = [f"{c} {runs[c][key]['ns_per_pair']['closure']:.2f} ns against the host loop's "
                f"{runs[c][key]['ns_per_pair']['forces']:.2f}" for c in names if key in runs[c]]
    return ("Cost of the closures (`bench/closure-*.json`: `tsph bench --repeat 3 [--closure c]`, one run, "
            "the bench's plain WCSPH cases, closure defaults; time per step relative to no closure):\n\n"
            + table(["case", "threads", "none: particle-steps/s"] + names, body)
            + "\n\nPer listed pair on the 2D default case, 2 threads, the closures' pair stages together "
            "and the host's force loop in the same run: " + "; ".join(per_pair) + ".")


def walls():
    """The laminar wall cases' convergence (sweeps over resolution at t = 0.25)."""
    out = []
    for case, what in (("poiseuille2d", "Poiseuille"), ("couette2d", "Couette")):
        rs = rows(f"walls/{case}/sweep.csv")
        if not rs:
            continue
        body, prev = [], None
        for r in rs:
            res = r["label"].split()[0].split("=")[1]
            v, e = num(r, "error_velocity_l2"), num(r, "error_energy_max")
            order = f"{math.log2(prev / v):.2f}" if prev and v else "–"
            body.append([res, f"{v:.2e}", order, f"{e:.2e}"])
            prev = v
        out.append(f"{what} start-up flow between walls, t = 0.25 L²/ν (`walls/{case}/sweep.csv`):\n\n"
                   + table(["particles across", "velocity L2", "order", "max energy error"], body))
    rs = rows("walls/eta2/sweep.csv")
    if rs:
        body = []
        for r in rs:
            kv = dict(x.split("=", 1) for x in r["label"].split())
            body.append([kv.get("sph.eta2", "–"), kv.get("resolution", "–"),
                         f"{num(r, 'error_velocity_l2'):.2e}"])
        out.append("Poiseuille, the pair terms' regularisation η²/h² (Morris's 0.01 against the wall cases' "
                   "1e-4), t = 0.25 (`walls/eta2/sweep.csv`):\n\n"
                   + table(["sph.eta2", "particles across", "velocity L2"], body))
    return "\n\n".join(out)


def energy_spread(run_dir, t_from):
    """(max − min)/mean of E over t ≥ t_from in a run's energy.csv."""
    p = os.path.join(HERE, run_dir, "energy.csv")
    if not os.path.exists(p):
        return None
    with open(p, newline="") as f:
        es = [float(r["kinetic_energy"]) for r in csv.DictReader(f) if float(r["t"]) >= t_from]
    return (max(es) - min(es)) / (sum(es) / len(es)) if es else None


def channel_glm():
    """GLM in the channel at Δy⁺ = 4: with and without noise, lower C0."""
    rs = rows("channel-glm/compare.csv")
    if not rs:
        return ""
    body = []
    for r in rs:
        s = run_summary(f"channel-glm/{run_folder(r['label'])}")
        p = os.path.join(HERE, "channel-glm", run_folder(r["label"]), "energy.csv")
        ec = None
        if os.path.exists(p):
            with open(p, newline="") as f:
                last = list(csv.DictReader(f))[-1]
            ec = float(last["compressional_energy"]) / float(last["kinetic_energy"])
        label = r["label"].replace("glm:wall=van_driest,u_tau=1,mixing_length=1000", "glm").replace("glm,", "glm: ")
        body.append([label, r["status"], f"{s.get('t_end', float('nan')):.4f}",
                     f"{ec:.2e}" if ec is not None else "–"])
    return ("GLM with the wall mixing length in the channel at Δy⁺ = 4 (Re_τ 180, to t = 0.3; "
            "`channel-glm/compare.csv`; compressional/kinetic energy at the last energy row):\n\n"
            + table(["variant", "status", "reached t", "E_c/E at the end"], body))


def ke_table(folder, re_tau, yp):
    """One k–ε channel run: its errors and the profile near the wall."""
    ke = run_summary(folder)
    if not ke:
        return ""
    e, w = ke.get("errors", {}), ke.get("walls") or {}
    prof = rows(f"{folder}/profiles.csv") or []
    near = [r for r in prof if num(r, "y") is not None and num(r, "y") < 1.0]
    cells = [[f"{num(r, 'y_plus'):.1f}", f"{num(r, 'U_plus'):.2f}",
              f"{math.log(num(r, 'y_plus')) / 0.41 + 5.2:.2f}", f"{num(r, 'nu_t'):.4f}"] for r in near[:4]]
    uc = max((num(r, "U_plus") for r in prof), default=float("nan"))
    spread = energy_spread(folder, 20.0)
    spread_text = f", E spread over t ≥ 20 {100 * spread:.1f} %" if spread is not None else ""
    dns = e.get("u_plus_reference")
    dns_text = f", U⁺ against the MKM DNS {dns:.4f}" if dns is not None else ""
    return (f"\n\nk–ε with log-law wall functions, Re_τ = {re_tau}, 20 particles across (first layer at "
            f"y⁺ = {yp}), free-slip walls, t = {ke.get('t_end', 0):.0f} δ/u_τ, profiles averaged over the last 5 "
            f"(`{folder}/`): status {ke.get('status')}, log_law "
            f"{e.get('log_law', float('nan')):.4f}{dns_text}, u_τ (walls) {w.get('u_tau', float('nan')):.4f}, "
            f"force balance {w.get('force_balance', float('nan')):+.3f}, U_c⁺ {uc:.2f}{spread_text}:\n\n"
            + table(["y⁺", "U⁺", "log law", "ν_t"], cells))


def channel():
    """The mixing-length channel at Re_τ 180 (compare at Δy⁺ = 2, a run at Δy⁺ = 4)."""
    runs = []
    rs = rows("channel/re180-dy2/compare.csv") or []
    for r in rs:
        runs.append((r["label"] + ", Δy⁺ = 2", f"channel/re180-dy2/{run_folder(r['label'])}"))
    runs.append(("eddy_viscosity (van Driest), Δy⁺ = 4", "channel/re180-dy4"))
    body = []
    for label, d in runs:
        s = run_summary(d)
        if not s:
            continue
        e, w = s.get("errors", {}), s.get("walls") or {}
        status = s.get("status", "–")
        if status != "complete":
            # A blown-up state's wall force says nothing; give when it stopped instead.
            w = {}
            status += f" at t = {s.get('t_end', float('nan')):.4f}"
        f = lambda x, fmt: fmt.format(x) if isinstance(x, (int, float)) else "–"
        body.append([label, status, f(e.get("u_plus"), "{:.4f}"), f(e.get("u_plus_reference"), "{:.4f}"),
                     f(e.get("log_law"), "{:.4f}"),
                     f(w.get("u_tau"), "{:.4f}"), f(w.get("force_balance"), "{:+.3f}"),
                     f(s.get("wall_seconds"), "{:.0f}")])
    ke_part = ""
    for folder, re_tau, yp in (("channel/k-epsilon-re1000", 1000, 50), ("channel/k-epsilon-re590", 590, 29.5)):
        ke_part += ke_table(folder, re_tau, yp)
    if not body:
        return ke_part.strip()
    return ("Turbulent channel, Re_τ = 180, 2D, t = 1 δ/u_τ from the exact mixing-length solution "
            "(`channel/`; u_plus: L2 of U⁺ against that solution; U⁺ vs MKM DNS: L2 of the profile over "
            "[0.5, 1] against Moser, Kim & Mansour's chan180; log_law: against ln y⁺/0.41 + 5.2 over "
            "30 < y⁺ < 54; u_τ from the wall force, imposed 1):\n\n" + table(
                ["closure", "status", "u_plus", "U⁺ vs MKM DNS", "log_law", "u_τ (walls)", "force balance",
                 "wall s"], body)
            + ke_part)


def settle_time(run_dir, t_from, tol=0.01):
    """The first energy row's t at which E is within `tol` of its mean over t ≥ t_from."""
    es = energy_series(run_dir, "t", "kinetic_energy")
    if not es:
        return None
    tail = [e for t, e in es if t >= t_from]
    mean = sum(tail) / len(tail)
    return (next((t for t, e in es if abs(e / mean - 1.0) < tol), None),
            max(abs(e / mean - 1.0) for e in tail))


def channel_rest():
    """The 2D channels started from rest (`flow.start = "rest"`) against the same started from
    the mixing-length solution: does a run reach the same steady state?"""
    runs = [("k–ε, Re_τ 1000", "mixing-length U, log-layer k, ε", "channel/k-epsilon-re1000"),
            ("k–ε, Re_τ 1000", "rest, k = ε = 10⁻⁴", "channel-rest/k-epsilon"),
            ("k–ε, Re_τ 1000", "rest, log-layer k, ε", "channel-rest/k-epsilon-eq"),
            ("mixing length, Re_τ 180, Δy⁺ 4", "exact solution", "channel/re180-dy4"),
            ("mixing length, Re_τ 180, Δy⁺ 4", "rest", "channel-rest/mixing-length-dy4")]
    body = []
    f = lambda x, fmt: fmt.format(x) if isinstance(x, (int, float)) else "–"
    for closure, start, d in runs:
        s = run_summary(d)
        if not s:
            continue
        t_from = s["effective_case"]["statistics"]["start"]
        e, w = s.get("errors", {}), s.get("walls") or {}
        prof = rows(f"{d}/profiles.csv") or []
        uc = max((num(r, "U_plus") for r in prof), default=None)
        reached, spread = settle_time(d, t_from) or (None, None)
        body.append([closure, start, s.get("status", "–"), f(s.get("t_end"), "{:.0f}"),
                     f(reached, "{:.1f}"), pct(spread, signed=False), f(uc, "{:.2f}"), f(e.get("u_plus"), "{:.4f}"),
                     f(e.get("log_law"), "{:.4f}"), f(w.get("u_tau"), "{:.4f}"),
                     f(w.get("force_balance"), "{:+.3f}"), f(s.get("wall_seconds"), "{:.0f}")])
    if not any(run_summary(d) for _, start, d in runs if start.startswith("rest")):
        return ""
    return ("The 2D channels from rest (`flow.start = \"rest\"`, `channel-rest/`) beside the same "
            "started from the mixing-length solution (t in δ/u_τ; within 1 %: the first t at which the "
            "kinetic energy is within 1 % of its mean over the profiles' averaging window, "
            "statistics.start to t_end, and its largest departure from that mean over the window; U_c⁺: the largest bin of profiles.csv; u_plus: L2 against the exact "
            "mixing-length solution; the errors and wall figures are the last state's):\n\n"
            + table(["closure", "start", "status", "t_end", "E within 1 % at t", "E spread in the window", "U_c⁺", "u_plus", "log_law",
                     "u_τ (walls)", "force balance", "wall s"], body))


def wall_trials():
    """The wall neighbours' continuity form in the 3D channel's first 0.6 δ/u_τ (`wall-trials`)."""
    rs = rows("wall-trials/sweep.csv")
    if not rs:
        return ""
    body = []
    for k, r in enumerate(rs):
        s = run_summary(f"wall-trials/run{k:03d}")
        form = next((w.split("=", 1)[1] for w in r["label"].split() if w.startswith("walls.continuity=")), "?")
        ins = s.get("instability") or {}
        reached = ins.get("t", s.get("t_end"))
        why = (ins.get("check") or "") if ins else ""
        body.append([form.strip('"'), r["status"], f"{reached:.3f}" if isinstance(reached, (int, float)) else "–", why or "–"])
    return ("The wall neighbours' continuity term in the 3D channel at Re_τ 180, 14 across, to t = 0.6 δ/u_τ "
            "(`wall-trials/sweep.csv`; `walls.continuity`):\n\n" + table(
                ["continuity form", "status", "t reached", "stopped by"], body))


def wall_trials_2d():
    """The wall continuity form in the 2D mixing-length channel at Δy⁺ = 2 and 4 (`wall-trials`)."""
    body = []
    for dy in (2, 4):
        d = f"wall-trials/channel2d-dy{dy}"
        for k, r in enumerate(rows(f"{d}/sweep.csv") or []):
            s = run_summary(f"{d}/run{k:03d}")
            e, w = s.get("errors", {}), s.get("walls") or {}
            form = next((x.split("=", 1)[1] for x in r["label"].split() if x.startswith("walls.continuity=")), "?")
            # Near the wall (y⁺ < 10): the particles' fluctuation energy in wall units, and the
            # mean pressure against the channel's mean (the profiles are plane and time averages).
            prof = rows(f"{d}/run{k:03d}/profiles.csv") or []
            near = [p for p in prof if num(p, "y_plus") < 10]
            mean = lambda ps, c: sum(num(p, c) for p in ps) / len(ps) if ps else float("nan")
            ut = (s.get("statistics") or {}).get("u_tau_force") or 1.0
            body.append([dy, form.strip('"'), r["status"], f"{e.get('u_plus', float('nan')):.2e}",
                         f"{w.get('force_balance', float('nan')):+.3f}", f"{w.get('u_tau', float('nan')):.3f}",
                         f"{e.get('log_law', float('nan')):.4f}", f"{mean(near, 'k') / ut ** 2:.3f}",
                         f"{mean(near, 'p') / mean(prof, 'p') - 1:+.4f}"])
    if not body:
        return ""
    return ("The same choice in the 2D mixing-length channel, Re_τ 180, t = 1 δ/u_τ from the model's exact "
            "solution (`wall-trials/channel2d-dy*/sweep.csv`; u_plus: L2 of U⁺ against that solution; force "
            "balance: the walls' drag against the body force, 0 when they balance; near-wall k⁺ and p: the "
            "profiles' mean over y⁺ < 10, p against the channel's mean):\n\n" + table(
                ["Δy⁺", "continuity form", "status", "u_plus", "force balance", "u_τ (walls)", "log_law",
                 "near-wall k⁺", "near-wall p / mean − 1"], body))


def channel3d():
    """The 3D channel at Re_τ 180 against MKM 1999: U⁺ and Reynolds-stress errors, and the
    near-wall peak of u'u'⁺ against the DNS's (7.0 at y⁺ ≈ 15) as the sign of turbulence."""
    rs = [(r, f"channel3d/{run_folder(r['label'])}") for r in rows("channel3d/compare.csv") or []]
    subs = [sub for sub in ("les", "wale", "van-driest") if rows(f"channel3d/{sub}/compare.csv")]
    for sub in subs:
        rs += [(r, f"channel3d/{sub}/{run_folder(r['label'])}") for r in rows(f"channel3d/{sub}/compare.csv") or []]
    if not rs:
        return ""
    f = lambda x, fmt: fmt.format(x) if isinstance(x, (int, float)) else "–"
    body = []
    for r, d in rs:
        s = run_summary(d)
        e, w = s.get("errors", {}), s.get("walls") or {}
        st = (s.get("statistics") or {}).get("reference_stress") or {}
        prof = rows(f"{d}/profiles.csv") or []
        uc = max((num(p, "U_plus") for p in prof), default=None)
        ut = (s.get("statistics") or {}).get("u_tau_force") or 1.0
        peak = max(((num(p, "uu") / ut ** 2, num(p, "y_plus")) for p in prof), default=None)
        fl = s.get("effective_case", {}).get("flow", {})
        nu = fl.get("velocity", 1.0) * fl.get("length", 1.0) / fl.get("reynolds", float("nan"))
        nut = num(prof[0], "nu_t") / nu if prof else None
        nut_max = max(((num(p, "nu_t") / nu, num(p, "y_plus")) for p in prof), default=None)
        body.append([r["label"], r["status"], f(e.get("u_plus_reference"), "{:.3f}"),
                     f(e.get("reynolds_stress"), "{:.3f}"),
                     " / ".join(f(st.get(k), "{:.2f}") for k in ("uu", "vv", "ww", "uv")),
                     f(e.get("log_law"), "{:.3f}"), f(uc, "{:.1f}"),
                     f"{peak[0]:.2f} at y⁺ {peak[1]:.0f}" if peak else "–", f(nut, "{:.2g}"),
                     f"{nut_max[0]:.2g} at y⁺ {nut_max[1]:.0f}" if nut_max else "–",
                     f(w.get("u_tau"), "{:.3f}"), sci(num(r, "particle_steps_per_s")), f(s.get("wall_seconds"), "{:.0f}")])
    def table_of(name):
        with open(os.path.join(ROOT, "reference/channel/mkm1999", name)) as fh:
            return [list(map(float, l.split())) for l in fh if l.strip() and not l.startswith("#")]
    uc_dns = max(r[2] for r in table_of("chan180.means"))
    uu_dns = max((r[2], r[1]) for r in table_of("chan180.reystress"))
    c = run_summary(rs[0][1]).get("effective_case", {})
    re_tau, res = c.get("flow", {}).get("reynolds", float("nan")), c.get("resolution", float("nan"))
    return (f"Turbulent channel in 3D, Re_τ = {re_tau:.0f}, 2πδ × 2δ × πδ, {res} particles across 2δ "
            f"(Δx⁺ = Δy⁺ = Δz⁺ = {2 * re_tau / res:.1f}), t = {c.get('t_end', float('nan')):g} δ/u_τ, "
            f"profiles averaged over [{c.get('statistics', {}).get('start', float('nan')):g}, "
            f"{c.get('t_end', float('nan')):g}], against Moser, Kim & Mansour 1999 "
            "(" + ", ".join(f"`channel3d/{sub + '/' if sub else ''}compare.csv`" for sub in [""] + subs)
            + ", all on one plot in `channel3d/all/`; relative L2 errors over the bins inside the DNS's y⁺ range; MKM: "
            f"U_c⁺ {uc_dns:.1f}, peak u'u'⁺ {uu_dns[0]:.2f} at y⁺ {uu_dns[1]:.0f}; u_τ from the wall force, "
            "imposed 1):\n\n" + table(
                ["closure", "status", "U⁺ vs DNS", "stresses vs DNS", "uu / vv / ww / uv", "log_law",
                 "U_c⁺", "peak u'u'⁺", "ν_t/ν, first bin", "max ν_t/ν", "u_τ (walls)", "particle-steps/s", "wall s"], body))


def block():
    parts = [
        "<!-- written by docs/results/readme_block.py from docs/results/; do not edit by hand -->",
        tgv2d(),
        sweep("resolution/sweep.csv", "Resolution (`resolution/sweep.csv`, default scheme):",
              ["error_decay_rate", "error_kinetic_energy", "error_velocity_l2"]),
        sweep("shifting/sweep.csv", "Shifting strength ζ (`shifting/sweep.csv`; ζ = 1 is Sun et al. 2017, "
              "ζ = 0.5 the default and identical to the c0-scaled form used before 2026-12-16):",
              ["error_decay_rate", "error_kinetic_energy", "error_velocity_l2"]),
        eight(),
        sweep("tgv3d-re100/sweep.csv", "3D Taylor–Green, Re = 100, t = 6, against Brachet et al. 1983 "
              "(`tgv3d-re100/sweep.csv`):", ["error_dissipation_l2", "error_dissipation_peak"]),
        tgv3d(),
        tgv3d("tgv3d-64", "64³"),
        tgv3d_cfl(),
        les_2d(),
        les_200(),
        les_200("1e4", ("les-200/re1e4", "les-200/re1e4-others", "les-200/re1e4-rest")),
        les_8x8(),
        les_dt(),
        les_viscosity(),
        re400("les-viscosity-3d"),
        les_3d(),
        re400("les-sigma-3d"),
        re400("re400-64/none", "64³", [("re400-64/msph-glass", "glass start"), ("re400-64/plain", "plain WCSPH"),
                                       ("re400-64/sps", "lattice start")]),
        re400_64_early(),
        re3000(),
        msph_start(),
        start_glass(),
        msph_start_2d(),
        walls(),
        channel(),
        channel_rest(),
        channel3d(),
        wall_trials(),
        wall_trials_2d(),
        channel_glm(),
        lagrangian(),
        peer(),
        bench(),
        roofline(),
        ab(),
        aim_64(),
        scaling(),
        aims(),
        geometry(),
        geometry_2d_lanes(),
        layouts(),
        fusion(),
        kernels(),
        kernels_wc2(),
        bench_closures(),
    ]
    return "\n\n".join(p for p in parts if p) + "\n"


def main():
    text = block()
    readme_path = os.path.join(ROOT, "README.md")
    readme = open(readme_path).read()
    if BEGIN not in readme or END not in readme:
        sys.exit("README.md lacks the results markers")
    a, rest = readme.split(BEGIN, 1)
    _, b = rest.split(END, 1)
    new = a + BEGIN + "\n" + text + END + b
    if "--check" in sys.argv:
        if new != readme:
            sys.exit("README.md's results block is not what docs/results/ gives: run docs/results/readme_block.py")
        return
    open(os.path.join(HERE, "readme_block.md"), "w").write(text)
    open(readme_path, "w").write(new)


if __name__ == "__main__":
    main()
