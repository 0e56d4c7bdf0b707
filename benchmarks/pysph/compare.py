#!/usr/bin/env python3
"""Reads what benchmarks/pysph/run.sh left in OUT and writes OUT/peer.json and OUT/peer.md.

    compare.py OUT SCHEME [SCHEME ...]
    compare.py --seconds RUN_DIR      # one run's solve seconds, appended by run.sh to RUN_DIR.times

For each PySPH scheme: solver wall time (its `.info` file's `cpu_time`, else the log's "Run
took", else the process wall time), particle-steps/s = 2500 × steps / that time with steps =
ceil(t_f / dt), dt = 0.25 h/(c0 + U) as the example sets it (h = Δx = 1/50, c0 = 10, U = 1:
4400 steps), and from its `results.npz` the kinetic energy against the exact one: the error at
t_f and the decay rate (a least-squares fit of ln E against t over all dumps, relative to the
exact rate 2b = −16π²/Re). tsph's figures come from its summary.json, whose `kinetic_energy`
and `decay_rate` errors are the same two measures. Each code's time is the median over run.sh's
REPEAT rounds (the `.times` files), with the fastest and slowest beside it; the errors are the
last round's (tsph's are the same bits every round).
"""
import json
import math
import os
import platform
import re
import sys

import numpy as np

N, TF, RE = 2500, 2.0, 100.0
DT = 0.25 * (1.0 / 50) / (10.0 + 1.0)
STEPS = math.ceil(TF / DT - 1e-9)


def solve_seconds(d, scheme):
    info = os.path.join(d, "taylor_green.info")
    if os.path.exists(info):
        with open(info) as f:
            t = json.load(f).get("cpu_time")
        if t:
            return float(t), "info cpu_time"
    log = d + ".log"
    if os.path.exists(log):
        m = re.findall(r"Run took:?\s*([0-9.]+)", open(log).read())
        if m:
            return float(m[-1]), "log"
    t0, t1 = map(float, open(d + ".wall").read().split())
    return t1 - t0, "process wall"


def run_seconds(d):
    """One run's solve seconds: tsph's summary.json `wall_seconds`, or PySPH's `solve_seconds`."""
    p = os.path.join(d, "summary.json")
    if os.path.exists(p):
        with open(p) as f:
            return float(json.load(f)["wall_seconds"]), "summary wall_seconds"
    return solve_seconds(d, None)


def timings(d):
    """The seconds of every round in round order (RUN_DIR.times, one per line; else the last
    run's only)."""
    p = d + ".times"
    if os.path.exists(p):
        v = [float(x) for x in open(p).read().split()]
        if v:
            return v
    return [run_seconds(d)[0]]


def median(v):
    v = sorted(v)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def energy_errors(d):
    r = np.load(os.path.join(d, "results.npz"))
    t, ke, ke_ex = r["t"], r["ke"], r["ke_ex"]
    rate = np.polyfit(t, np.log(ke), 1)[0]
    return float(ke[-1] / ke_ex[-1] - 1.0), float(rate / (-16 * math.pi**2 / RE) - 1.0)


def machine():
    """The CPU's name, family and model numbers and vector extensions (/proc/cpuinfo): the hosts
    differ from day to day under one name, as in `tsph bench`'s description."""
    info = {}
    try:
        for line in open("/proc/cpuinfo"):
            k, _, v = line.partition(":")
            info.setdefault(k.strip(), v.strip())
    except OSError:
        pass
    num = lambda k: int(info[k]) if info.get(k, "").isdigit() else None
    flags = info.get("flags", "").split()
    ext = [f for f in ("avx", "avx2", "fma", "avx512f", "avx512vl") if f in flags]
    return {"cpu": info.get("model name", "unknown"), "cpu_family": num("cpu family"),
            "cpu_model": num("model"), "vector_extensions": " ".join(ext),
            "logical_cpus": os.cpu_count(), "os": platform.platform()}


def main():
    if sys.argv[1] == "--seconds":
        print(f"{run_seconds(sys.argv[2])[0]:.6f}")
        return
    out, schemes = sys.argv[1], sys.argv[2:]
    with open(os.path.join(out, "tsph", "summary.json")) as f:
        s = json.load(f)
    times = timings(os.path.join(out, "tsph"))
    tsph = {
        "code": "tsph",
        "scheme": "wcsph_kdk (δ-SPH, shifting; cases/tgv2d.toml)",
        "threads": s["threads"],
        "particles": s["particles"],
        "steps": s["steps"],
        "seconds": median(times),
        "seconds_rounds": times,
        "particle_steps_per_second": s["particles"] * s["steps"] / median(times),
        "kinetic_energy_error": s["errors"]["kinetic_energy"],
        "decay_rate_error": s["errors"]["decay_rate"],
    }
    rows = [tsph]
    for sc in schemes:
        d = os.path.join(out, f"pysph-{sc}")
        src = run_seconds(d)[1]
        times = timings(d)
        secs = median(times)
        try:
            ke, rate = energy_errors(d)
        except (OSError, KeyError) as e:
            ke, rate = float("nan"), float("nan")
            print(f"compare.py: pysph {sc}: no energy history ({e})", file=sys.stderr)
        rows.append({
            "code": "PySPH 1.0b2",
            "scheme": sc,
            "threads": int(os.environ.get("THREADS", "2")),
            "particles": N,
            "steps": STEPS,
            "seconds": secs,
            "seconds_rounds": times,
            "seconds_from": src,
            "particle_steps_per_second": N * STEPS / secs,
            "kinetic_energy_error": ke,
            "decay_rate_error": rate,
        })
    fastest = max(rows[1:], key=lambda r: r["particle_steps_per_second"]) if schemes else None
    for r in rows[1:]:
        r["tsph_speed_ratio"] = tsph["particle_steps_per_second"] / r["particle_steps_per_second"]
        # Round k of tsph against round k of this scheme (run.sh interleaves them).
        if len(r["seconds_rounds"]) == len(tsph["seconds_rounds"]):
            r["tsph_speed_ratio_rounds"] = [
                (tsph["particles"] * tsph["steps"] / a) / (r["particles"] * r["steps"] / b)
                for a, b in zip(tsph["seconds_rounds"], r["seconds_rounds"])]
    doc = {"machine": machine(), "rounds": len(tsph["seconds_rounds"]), "case": "2D Taylor–Green, Re 100, 50², t_f 2, perturbation 0.1",
           "rows": rows, "fastest_peer": fastest and fastest["scheme"]}
    with open(os.path.join(out, "peer.json"), "w") as f:
        json.dump(doc, f, indent=1)
    md = ["| code | scheme | threads | steps | solve s (median) | fastest–slowest s | particle-steps/s | tsph ÷ this | E(t_f)/E_exact − 1 | decay-rate error |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = f"{r['tsph_speed_ratio']:.1f}×" if "tsph_speed_ratio" in r else "1"
        md.append(f"| {r['code']} | {r['scheme']} | {r['threads']} | {r['steps']} | {r['seconds']:.2f} | "
                  f"{min(r['seconds_rounds']):.2f}–{max(r['seconds_rounds']):.2f} | "
                  f"{r['particle_steps_per_second']:.3g} | {ratio} | {r['kinetic_energy_error']:+.3f} | "
                  f"{r['decay_rate_error']:+.3f} |")
    md.append("")
    m = doc["machine"]
    md.append(f"Machine: {m['cpu']} (family {m.get('cpu_family')}, model {m.get('cpu_model')}; "
              f"{m.get('vector_extensions') or 'no AVX'}), {m['logical_cpus']} logical CPUs; "
              f"{len(tsph['seconds_rounds'])} rounds, each code's median. "
              "Written by benchmarks/pysph/compare.py from the runs of benchmarks/pysph/run.sh.")
    text = "\n".join(md) + "\n"
    with open(os.path.join(out, "peer.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
