#!/usr/bin/env python3
"""One tsph binary, several settings of a speed-only option, timed in turns.

`sph.pair_geometry` (and `sph.fuse_derived`) change where the pair passes get their geometry,
never the arithmetic: every setting of a case must give the same energy.csv bytes, which this
checks. This host's speed moves by tens of per cent between runs, so the settings run in turns,
ROUNDS times, each a `tsph run` of the case, and the table gives each setting's best and median
round with the phase times from summary.json (neighbours = the geometry pass, with the derived
fields when they are fused into it; forces = the force loop) and the peak resident memory.

    benchmarks/modes.py --out docs/results/bench/indexed --rounds 4 \\
        --case "3D default 32³=cases/tgv3d.toml:t_end=0.3" \\
        --mode stored=sph.pair_geometry=stored --mode indexed=sph.pair_geometry=indexed

`--simd LABEL=VALUE` adds a setting that is the same binary and case run with
`TSPH_SIMD=VALUE` (`off`: the scalar loops; `avx2`: four lanes where the CPU has AVX-512; the
same bits, so this times one code path against another):

    benchmarks/modes.py --out docs/results/bench/lanes8 --rounds 8 \\
        --case "3D default 32³=cases/tgv3d.toml:t_end=0.3" --simd four=avx2 --simd eight=on

`--binary LABEL=PATH` adds a setting that is another tsph binary with the case as it is (a
speed-only code change against its base, timed in the same turns; the same-bits check then
compares the two builds):

    benchmarks/modes.py --out docs/results/bench/turns-b5a641e --rounds 5 \\
        --case "3D default 32³=cases/tgv3d.toml:t_end=0.3" \\
        --binary base=target/ab-worktree-b5a641e/target/release/tsph --binary new=target/release/tsph

`--bits-may-differ`: for a change that reorders floating-point sums (a particle order), the
table gives the largest relative difference of E(t) where the bits differ, and the run does not
fail on it.

Writes OUT/modes.json (every round) and OUT/modes.md (the table); `--retable` writes the
table again from OUT/modes.json.
"""
import argparse, json, os, shutil, statistics, subprocess, sys


def run(tsph, case, sets, out, env=None):
    shutil.rmtree(out, ignore_errors=True)
    cmd = [tsph, "run", case, "--out", out, "--set", "output.snapshots=false"]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env={**os.environ, **(env or {})})
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    with open(os.path.join(out, "energy.csv"), "rb") as f:
        energy = f.read()
    ph = s["phase_seconds"]
    return {"wall": s["wall_seconds"], "neighbours": ph["neighbours"], "forces": ph["forces"],
            "list_build": ph["list_build"], "output": ph.get("output"), "sps": s["particle_steps_per_second"],
            "rss": s.get("peak_rss_bytes"), "simd": s.get("simd"),
            "git_commit": s.get("provenance", {}).get("git_commit")}, energy


def energy_gap(a, b):
    """The largest relative difference of E(t) (energy.csv's kinetic_energy) between two runs'
    files, row by row; infinite if their rows differ in number or time."""
    def rows(text):
        lines = text.decode().splitlines()
        k = lines[0].split(",").index("kinetic_energy")
        return [(l.split(",")[0], float(l.split(",")[k])) for l in lines[1:]]
    ra, rb = rows(a), rows(b)
    if len(ra) != len(rb) or any(x[0] != y[0] for x, y in zip(ra, rb)):
        return float("inf")
    return max((abs(y[1] / x[1] - 1.0) for x, y in zip(ra, rb) if x[1] != 0.0), default=0.0)


def write_table(doc, out):
    """OUT/modes.md from the rounds: per case and setting, best / median and the wall time's
    ratio to the first setting's, round by round (runs of one round are taken together)."""
    # The output phase (energy.csv rows with their diagnostics, spectra, snapshots) where the
    # rounds recorded it (modes.json files older than its column have none).
    has_out = any(x.get("output") is not None for c in doc["cases"]
                  for rs in c["modes"].values() for x in rs)
    lines = ["| case | setting | wall s best / median | geometry pass s | force loop s | "
             + ("output s | " if has_out else "") +
             "particle-steps/s median | peak RSS MB | wall ÷ first setting, round by round: "
             "median (range) | same bits |", "|" + "---|" * (10 if has_out else 9)]
    simd = commit = None
    for c in doc["cases"]:
        first = next(iter(c["modes"].values()))
        for m, rs in c["modes"].items():
            def bm(k):
                v = [x[k] for x in rs]
                return f"{min(v):.2f} / {statistics.median(v):.2f}"
            rss = max(x["rss"] or 0 for x in rs) / 1e6
            sps = statistics.median(x["sps"] for x in rs)
            ratios = [x["wall"] / f["wall"] for x, f in zip(rs, first)]
            simd, commit = rs[0].get("simd"), rs[0].get("git_commit")
            binary = doc["modes"][m][0].startswith("binary ") if doc["modes"][m] else False
            env = doc["modes"][m][0].startswith("TSPH_SIMD=") if doc["modes"][m] else False
            label = f"{m} ({rs[0].get('git_commit')})" if binary else m
            label = f"{m} (simd {simd})" if env else label
            ocol = f"{bm('output')} | " if has_out else ""
            lines.append(f"| {c['case']} | {label} | {bm('wall')} | {bm('neighbours')} | "
                         f"{bm('forces')} | {ocol}{sps:.3e} | {rss:.0f} | "
                         f"{statistics.median(ratios):.2f} ({min(ratios):.2f}–{max(ratios):.2f}) | "
                         f"{same_bits(c)} |")
    gaps = any(not c["same_bits"] and "energy_gap" in c for c in doc["cases"])
    settings = "; ".join(f"{m}: `{', '.join(s)}`" for m, s in doc["modes"].items())
    builds = any(s and s[0].startswith("binary ") for s in doc["modes"].values())
    envs = any(s and s[0].startswith("TSPH_SIMD=") for s in doc["modes"].values())
    title = "tsph builds timed in turns" if builds else "Pair-geometry settings timed in turns"
    title = "SIMD code paths timed in turns" if envs and not builds else title
    which = "each build's commit in its row" if builds else f"tsph {commit}"
    md = (f"# {title}\n\n`benchmarks/modes.py`, {doc['rounds']} "
          f"rounds, 2 threads, simd {simd}, {which}. Settings: {settings}. Same bits: every "
          "setting's energy.csv equal to the first's, byte for byte"
          + ("; where not, the largest relative difference of E(t) from the first's, row by row"
             if gaps else "") + ".\n\n" + "\n".join(lines) + "\n")
    with open(os.path.join(out, "modes.md"), "w") as f:
        f.write(md)
    return md


def same_bits(case):
    """The table's last column: yes, or NO with the E(t) gap where modes.json records it."""
    if case["same_bits"]:
        return "yes"
    gap = case.get("energy_gap")
    return "NO" if gap is None else f"NO (E(t) within {gap:.1e})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tsph", default="target/release/tsph")
    ap.add_argument("--out", required=True)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--case", action="append", default=[], help="LABEL=FILE[:k=v,...]")
    ap.add_argument("--mode", action="append", default=[], help="LABEL=k=v[,k=v...]")
    ap.add_argument("--binary", action="append", default=[], help="LABEL=PATH (another tsph)")
    ap.add_argument("--simd", action="append", default=[], help="LABEL=VALUE (TSPH_SIMD)")
    ap.add_argument("--retable", action="store_true", help="only write OUT/modes.md again")
    ap.add_argument("--bits-may-differ", action="store_true",
                    help="a change that reorders sums: report E(t)'s gap instead of failing")
    a = ap.parse_args()
    if a.retable:
        with open(os.path.join(a.out, "modes.json")) as f:
            print(write_table(json.load(f), a.out))
        return
    cases = []
    for c in a.case:
        label, spec = c.split("=", 1)
        path, _, sets = spec.partition(":")
        cases.append((label, path, [s for s in sets.split(",") if s]))
    modes = [(m.split("=", 1)[0], m.split("=", 1)[1].split(","), a.tsph, {}) for m in a.mode]
    modes += [(b.split("=", 1)[0], [], b.split("=", 1)[1], {}) for b in a.binary]
    modes += [(e.split("=", 1)[0], [], a.tsph, {"TSPH_SIMD": e.split("=", 1)[1]})
              for e in a.simd]
    os.makedirs(a.out, exist_ok=True)
    tmp = os.path.join(a.out, ".runs")
    rounds, same = {}, {}
    for r in range(a.rounds):
        for label, path, sets in cases:
            for mode, msets, tsph, env in modes:
                res, energy = run(tsph, path, sets + msets, os.path.join(tmp, "run"), env)
                rounds.setdefault(label, {}).setdefault(mode, []).append(res)
                first = same.setdefault(label, {"energy": energy, "same": True, "de": 0.0})
                first["same"] &= first["energy"] == energy
                first["de"] = max(first["de"], energy_gap(first["energy"], energy))
                print(f"round {r + 1} {label} {mode}: {res['wall']:.2f} s", file=sys.stderr)
    shutil.rmtree(tmp, ignore_errors=True)
    doc = {"tsph": a.tsph, "rounds": a.rounds,
           "cases": [{"case": l, "file": p, "sets": s, "same_bits": same[l]["same"],
                      "energy_gap": same[l]["de"],
                      "modes": {m: rounds[l][m] for m, _, _, _ in modes}} for l, p, s in cases],
           "modes": {m: s or [f"TSPH_SIMD={e['TSPH_SIMD']}"] if e else s or [f"binary {t}"]
                     for m, s, t, e in modes}}
    with open(os.path.join(a.out, "modes.json"), "w") as f:
        json.dump(doc, f, indent=1)
    print(write_table(doc, a.out))
    if not a.bits_may_differ and not all(c["same_bits"] for c in doc["cases"]):
        sys.exit("settings gave different bits")


if __name__ == "__main__":
    main()
