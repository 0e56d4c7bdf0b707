#!/usr/bin/env python3
"""Tabulates benchmarks/ab.sh's rounds: per bench case and thread count, each binary's median
particle-steps/s over the rounds, the ratio of the medians, the ratio of the best rounds (this
host's noise only ever slows a run, so the fastest round is the least disturbed), the range of
the paired ratios (round R's new over round R's base, timed one after the other), and each
pass's median ns per listed pair. Writes OUT/ab.json and OUT/ab.md and prints the table."""
import glob
import json
import os
import statistics
import sys


def load(out, which):
    runs = [json.load(open(p)) for p in sorted(glob.glob(os.path.join(out, f"{which}-*.json")))]
    if not runs:
        sys.exit(f"ab.py: no {which}-*.json in {out}")
    return runs


def per_row(runs):
    rows = {}
    for run in runs:
        for r in run["rows"]:
            rows.setdefault((r["case"], r["threads"]), []).append(r)
    return rows


def med(rs, f):
    return statistics.median(f(r) for r in rs)


def main(out):
    base, new = load(out, "base"), load(out, "new")
    b, n = per_row(base), per_row(new)
    table = []
    for key in b:
        if key not in n:
            continue
        sb = med(b[key], lambda r: r["particle_steps_per_second"])
        sn = med(n[key], lambda r: r["particle_steps_per_second"])
        passes = {p: (med(b[key], lambda r: r["ns_per_pair"][p]), med(n[key], lambda r: r["ns_per_pair"][p]))
                  for p in ("neighbours", "derived", "forces", "rebuild")}
        best_b = max(r["particle_steps_per_second"] for r in b[key])
        best_n = max(r["particle_steps_per_second"] for r in n[key])
        paired = [rn["particle_steps_per_second"] / rb["particle_steps_per_second"]
                  for rb, rn in zip(b[key], n[key])]
        table.append({"case": key[0], "threads": key[1], "dimension": n[key][0]["dimension"],
                      "stored_geometry": n[key][0]["stored_geometry"],
                      "geometry": n[key][0].get("geometry", ""), "base_sps": sb, "new_sps": sn,
                      "ratio": sn / sb, "best_ratio": best_n / best_b,
                      "paired_ratios": paired, "ns_per_pair": passes,
                      "base_sps_rounds": [r["particle_steps_per_second"] for r in b[key]],
                      "new_sps_rounds": [r["particle_steps_per_second"] for r in n[key]]})
    # The new binary's flags: ab.sh's, or, when the rounds are only tabulated again, those the
    # run recorded.
    flags = os.environ.get("AB_NEW_RUSTFLAGS")
    if flags is None:
        old = os.path.join(out, "ab.json")
        flags = json.load(open(old)).get("new_rustflags", "") if os.path.exists(old) else ""
    res = {"base": base[0]["machine"], "new": new[0]["machine"], "new_rustflags": flags,
           "rounds": len(base), "repeat": base[0]["repeat"], "rows": table}
    json.dump(res, open(os.path.join(out, "ab.json"), "w"), indent=1)
    fmt = lambda p, d: f"{d[p][0]:.2f} → {d[p][1]:.2f}"
    built = f" built with RUSTFLAGS=\"{flags}\"" if flags else ""
    lines = [f"tsph {res['base']['git_commit']} (base) against {res['new']['git_commit']}{built} (new), "
             f"{res['new']['cpu']}, {res['new']['logical_cpus']} logical CPUs; {len(base)} rounds "
             f"of `tsph bench --repeat {res['repeat']}`, each base then new; medians over the rounds.",
             "",
             "| case | threads | base particle-steps/s | new particle-steps/s | new ÷ base (medians) "
             "| new ÷ base (best rounds) | new ÷ base, round by round | ns/pair list + geometry "
             "| ns/pair derived | ns/pair forces |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        d = t["ns_per_pair"]
        lines.append(f"| {t['case']} | {t['threads']} | {t['base_sps']:.3e} | {t['new_sps']:.3e} | "
                     f"{t['ratio']:.2f}× | {t['best_ratio']:.2f}× | "
                     f"{min(t['paired_ratios']):.2f}–{max(t['paired_ratios']):.2f}× | {fmt('neighbours', d)} | {fmt('derived', d)} | {fmt('forces', d)} |")
    text = "\n".join(lines) + "\n"
    open(os.path.join(out, "ab.md"), "w").write(text)
    print(text, end="")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/bench/ab")
