//! `tsph bench`: throughput of the 2D and 3D Taylor–Green cases on 1 and 2 threads, each timed
//! from just after a list rebuild over at least a given number of steps, on to the end of the
//! rebuild interval it is in (so whole intervals). Figures: particle-steps/s, pair
//! interactions/s and ns per pair per pass.

use crate::case;
use crate::closures::Plugin;
use crate::sim::Sim;
use std::path::Path;
use std::time::Instant;
use tsph_sdk::{Dim, D2, D3};

/// One measured configuration.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    /// Label.
    pub case: String,
    /// Threads.
    pub threads: usize,
    /// Particles.
    pub particles: usize,
    /// Steps timed.
    pub steps: u64,
    /// Wall seconds.
    pub seconds: f64,
    /// Particle-steps per second.
    pub particle_steps_per_second: f64,
    /// Pair interactions per second (all passes).
    pub pair_interactions_per_second: f64,
    /// Dimension.
    pub dimension: usize,
    /// Listed (Verlet) neighbour pairs per particle.
    pub neighbours_per_particle: f64,
    /// Of those, the pairs within the support (the active list the passes visit), at the end.
    pub active_pairs_per_particle: f64,
    /// Pair passes per step.
    pub passes: u64,
    /// Share of time in neighbour search.
    pub neighbour_share: f64,
    /// Wall time per listed pair and step of each pass (ns, all threads together): the list
    /// and its geometry, the derived fields, the host's force loop, the closure's pair stages.
    pub ns_per_pair: PassCost,
    /// Bytes per particle the state's arrays hold ([`Sim::array_bytes`]; the run's peak
    /// resident memory is in its `summary.json`).
    pub bytes_per_particle: f64,
    /// Whether the active list was built (its geometry stored or indexed: `sph.pair_geometry`).
    pub stored_geometry: bool,
    /// `stored` (x_ij, r, W, F per active pair), `indexed` (j, image code, W, F; x_ij and r
    /// recomputed), `indices` (j and image code; x_ij, r, W and F recomputed) or `computed`
    /// (no per-pair array). Older files lack it (stored or computed
    /// as `stored_geometry` says).
    pub geometry: String,
    /// Whether the derived fields were computed inside the geometry pass (`ns_per_pair`'s
    /// `neighbours` then holds both, `derived` nothing).
    pub fused_derived: bool,
    /// Each round's particle-steps per second, in round order (the row is the median round):
    /// their spread is the host's scatter while the bench ran.
    pub round_rates: Vec<f64>,
    /// List rebuilds in the timed steps (the window ends at the end of a rebuild interval).
    pub rebuilds: u64,
}

/// ns per listed pair and step, by pass.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PassCost {
    /// The list (sort and Verlet list build, amortised over the steps) and the geometry pass.
    pub neighbours: f64,
    /// Of `neighbours`, the sort and list build.
    pub rebuild: f64,
    pub derived: f64,
    pub forces: f64,
    pub closure: f64,
}

/// The bench case: plain WCSPH (the defaults of the case format), or with `default_scheme` the
/// shipped cases' scheme (δ-SPH 0.1, shifting 0.5, a 0.1 Δx start perturbation:
/// `cases/tgv2d.toml`, `cases/tgv3d.toml`).
fn case_text(dim: u32, res: u64, closure: Option<&str>, default_scheme: bool) -> String {
    let flow = if dim == 2 {
        "[flow]\nkind = \"taylor_green_2d\"\nreynolds = 100.0\n"
    } else {
        "[flow]\nkind = \"taylor_green_3d\"\nreynolds = 1600.0\n"
    };
    let mut s = format!(
        "dimension = {dim}\nresolution = {res}\nt_end = 1.0\nseed = 1\n{flow}{}[output]\nsnapshots = false\n",
        if default_scheme { "perturbation = 0.1\n[sph]\ndelta_sph = 0.1\nshifting = 0.5\n" } else { "" }
    );
    if let Some(c) = closure {
        // The plugin's own defaults: bench works for any closure, not only mixing-length ones.
        s.push_str(&format!("[closure]\nname = \"{c}\"\n"));
    }
    s
}

/// Loads the bench case with the user's `sets` (`tsph bench --set`, e.g. a pair-geometry
/// layout) and applies the closure's declared requirements (as `compare` does), so that e.g.
/// `msph` runs with the summation density it needs.
fn load_with_requirements(
    text: &str,
    plugin: Option<&Plugin>,
    sets: &[String],
) -> Result<case::LoadedCase, String> {
    let lc = case::load_str(text, Path::new("bench.toml"), sets)?;
    let Some(p) = plugin else {
        return Ok(lc);
    };
    let inst = p.create(&toml::Table::new(), &crate::sim::scene_of(&lc.case))?;
    let mut all = sets.to_vec();
    all.extend(crate::report::compare::requirements_as_sets(
        &lc.case,
        &inst.spec.requires,
    ));
    case::load_str(text, Path::new("bench.toml"), &all)
}

fn measure<D: Dim>(
    label: &str,
    text: &str,
    steps: u64,
    threads: usize,
    (plugin, sets): (Option<&Plugin>, &[String]),
) -> Result<BenchRow, String> {
    let lc = load_with_requirements(text, plugin, sets)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    pool.install(|| {
        let mut sim = Sim::<D>::new(&lc.case)?;
        if let Some(p) = plugin {
            let inst = p.create(
                &lc.case
                    .closure
                    .as_ref()
                    .map(|c| c.params.clone())
                    .unwrap_or_default(),
                &sim.scene,
            )?;
            sim.attach(inst)?;
        }
        sim.evaluate(0.0)?;
        // Warm up to the end of the first rebuild interval, then reset the counters.
        timed_steps(&mut sim, 1)?;
        sim.times = Default::default();
        sim.pair_interactions = 0;
        let rebuilds0 = sim.rebuilds;
        let t0 = Instant::now();
        let steps = timed_steps(&mut sim, steps)?;
        let s = t0.elapsed().as_secs_f64();
        let n = sim.n();
        let per_pair = 1e9 / (steps as f64 * sim.nb.pairs().max(1) as f64);
        let t = &sim.times;
        Ok(BenchRow {
            case: label.into(),
            threads,
            particles: n,
            steps,
            seconds: s,
            particle_steps_per_second: n as f64 * steps as f64 / s,
            pair_interactions_per_second: sim.pair_interactions as f64 / s,
            dimension: D::D,
            neighbours_per_particle: sim.nb.pairs() as f64 / n as f64,
            active_pairs_per_particle: sim.active_pairs() as f64 / n as f64,
            passes: sim.pair_passes,
            neighbour_share: sim.times.neighbours / s,
            ns_per_pair: PassCost {
                neighbours: t.neighbours * per_pair,
                rebuild: (t.sort + t.list_build) * per_pair,
                derived: t.derived_fields * per_pair,
                forces: t.forces * per_pair,
                closure: t.closure_pair * per_pair,
            },
            bytes_per_particle: sim.array_bytes() as f64 / n as f64,
            stored_geometry: sim.stores_geometry(),
            geometry: sim.pair_geometry_layout().into(),
            fused_derived: sim.fuses_derived(),
            round_rates: Vec::new(),
            rebuilds: sim.rebuilds - rebuilds0,
        })
    })
}

/// At most this many steps are added to find the end of a rebuild interval (the bench's
/// plain and default cases rebuild every 7 to 13 steps, with δ-LES-SPH up to every 37 in the
/// files of e13c6e6; a flow that never moves half the skin is timed as asked).
const CYCLE_CAP: u64 = 64;

/// Advances `sim` (which has just rebuilt its list) at least `min` steps and on to the end of
/// the interval between rebuilds it is in, so the window holds whole intervals: the list
/// builds' share of the figure is then the run's own, whatever the step count. With a fixed
/// count instead, 12 steps held one build where a run has one per 7 steps, and the larger
/// sizes of the scaling set, timed over fewer steps, looked cheaper. Returns the steps timed.
fn timed_steps<D: Dim>(sim: &mut Sim<D>, min: u64) -> Result<u64, String> {
    let mut n = 0;
    let mut last = sim.rebuilds;
    loop {
        let dt = sim.compute_dt();
        sim.advance(dt)?;
        n += 1;
        let rebuilt = sim.rebuilds > last;
        last = sim.rebuilds;
        // Each interval is the steps after one rebuild through the next (a step rebuilds
        // before its evaluation), so the window ends with a step that rebuilt.
        if n >= min && (rebuilt || n >= min + CYCLE_CAP) {
            return Ok(n);
        }
    }
}

/// The machine the figures were measured on: CPU model, family and model numbers, the vector
/// extensions the pair passes can use, cache sizes, logical CPUs, OS, tsph build. The hosts
/// these sessions run on change from day to day under the same "AMD EPYC" name (the same
/// code's 64³ run took 1.8× as long on one as on another), so a figure without them cannot be
/// compared.
pub fn machine() -> serde_json::Value {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |key: &str| {
        info.lines()
            .find(|l| l.split_once(':').is_some_and(|(k, _)| k.trim() == key))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    let number = |key: &str| field(key).and_then(|v| v.parse::<u32>().ok());
    serde_json::json!({
        "cpu": field("model name").unwrap_or_else(|| "unknown".into()),
        "cpu_family": number("cpu family"),
        "cpu_model": number("model"),
        "vector_extensions": vector_extensions(),
        "cache_kib": cache_kib(),
        "logical_cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        "simd": crate::simd(),
        "os": std::env::consts::OS,
        "tsph_version": env!("CARGO_PKG_VERSION"),
        "git_commit": env!("TSPH_GIT_COMMIT"),
        "rustc": env!("TSPH_RUSTC_VERSION"),
    })
}

/// The vector extensions detected at run time that the pair passes' compiled versions use
/// (`multiversion`: AVX2, and AVX-512F/VL for the 3D force and derived lanes' register file).
fn vector_extensions() -> String {
    #[cfg(target_arch = "x86_64")]
    {
        let mut v = Vec::new();
        macro_rules! has {
            ($($f:tt),*) => {$(if std::arch::is_x86_feature_detected!($f) { v.push($f); })*};
        }
        has!("avx", "avx2", "fma", "avx512f", "avx512vl");
        v.join(" ")
    }
    #[cfg(not(target_arch = "x86_64"))]
    String::new()
}

/// The first CPU's data and unified caches by level, in KiB (Linux sysfs), e.g. `L1d 48, L2
/// 1024, L3 32768`; empty where sysfs does not say.
fn cache_kib() -> String {
    let levels: Vec<String> = crate::roofline::caches()
        .into_iter()
        .filter(|(_, kind, _)| kind != "Instruction")
        .map(|(level, kind, bytes)| {
            let tag = if kind == "Data" { "d" } else { "" };
            format!("L{level}{tag} {}", bytes >> 10)
        })
        .collect();
    levels.join(", ")
}

/// Runs the benchmark set; `scale` multiplies the step counts, and each configuration is timed
/// `repeat` times, in rounds that time each once, and reported by its median (one timing on a
/// shared machine is noise).
///
/// With `scaling`, the set is plain WCSPH at about 10⁴, 10⁵ and 10⁶ particles in 2D and 3D on
/// two threads instead (at least 12 timed steps each, on to the end of a rebuild interval, so
/// that every size pays its list builds at the run's own rate): the cost per particle-step
/// should not depend on N.
pub fn run(
    scale: f64,
    repeat: usize,
    (plugin, sets): (Option<&Plugin>, &[String]),
    scaling: bool,
    mut report: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, String> {
    let name = plugin.map(|p| p.info.name.as_str());
    let standard: &[(&str, u32, u64, u64, bool)] = &[
        ("tgv2d 50^2 plain", 2, 50, 400, false),
        ("tgv2d 50^2 default case", 2, 50, 400, true),
        ("tgv2d 100^2 plain", 2, 100, 100, false),
        ("tgv2d 200^2 plain", 2, 200, 25, false),
        ("tgv3d 32^3 plain", 3, 32, 8, false),
        ("tgv3d 32^3 default case", 3, 32, 8, true),
    ];
    let sizes: &[(&str, u32, u64, u64, bool)] = &[
        ("tgv2d 100^2 plain", 2, 100, 200, false),
        ("tgv2d 316^2 plain", 2, 316, 24, false),
        ("tgv2d 1000^2 plain", 2, 1000, 12, false),
        ("tgv3d 22^3 plain", 3, 22, 100, false),
        ("tgv3d 46^3 plain", 3, 46, 12, false),
        ("tgv3d 100^3 plain", 3, 100, 12, false),
    ];
    let (cfgs, thread_counts): (_, &[usize]) = if scaling {
        (sizes, &[2])
    } else {
        (standard, &[1, 2])
    };
    // Each configuration's case text and step count, made once.
    let jobs: Vec<_> = cfgs
        .iter()
        .flat_map(|&(label, dim, res, steps, default_scheme)| {
            let steps = ((steps as f64 * scale).round() as u64).max(1);
            let text = case_text(dim, res, name, default_scheme);
            thread_counts
                .iter()
                .map(move |&t| (label, dim, text.clone(), steps, t))
        })
        .collect();
    // In rounds, each timing every configuration once: a slow spell of a shared host then
    // falls on all of them alike, not on one configuration's repeats (whose figure the
    // scaling rows compare with the others').
    let mut runs: Vec<Vec<BenchRow>> = jobs.iter().map(|_| Vec::new()).collect();
    for _ in 0..repeat.max(1) {
        for (&(label, dim, ref text, steps, threads), out) in jobs.iter().zip(&mut runs) {
            out.push(if dim == 2 {
                measure::<D2>(label, text, steps, threads, (plugin, sets))?
            } else {
                measure::<D3>(label, text, steps, threads, (plugin, sets))?
            });
        }
    }
    let mut rows = Vec::new();
    for mut r in runs {
        let rates = r.iter().map(|x| x.particle_steps_per_second).collect();
        r.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
        let mut median = r.swap_remove(r.len() / 2);
        median.round_rates = rates;
        report(&median);
        rows.push(median);
    }
    Ok(rows)
}

/// The default-scheme rows on two threads against the roofline of this machine (measured on
/// two threads; see [`crate::roofline`]): per case, each pass's model, limit and measured ns per
/// listed pair (the geometry pass without the amortised list build).
pub fn roofline(rows: &[BenchRow]) -> Result<serde_json::Value, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .map_err(|e| e.to_string())?;
    let m = pool.install(crate::roofline::machine);
    let cases: Vec<serde_json::Value> = rows
        .iter()
        .filter(|r| r.threads == 2 && r.case.contains("default case"))
        .map(|r| {
            let c = &r.ns_per_pair;
            let active = r.active_pairs_per_particle / r.neighbours_per_particle;
            let pairs = r.neighbours_per_particle * r.particles as f64;
            let measured = [c.neighbours - c.rebuild, c.derived, c.forces];
            let layout = (r.fused_derived, r.geometry.as_str());
            let passes = crate::roofline::limits(&m, r.dimension, active, pairs, measured, layout);
            serde_json::json!({"case": r.case, "active_fraction": active, "passes": passes})
        })
        .collect();
    Ok(serde_json::json!({"machine": m, "cases": cases}))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The timed window holds whole rebuild intervals: it ends with a step that rebuilt, and
    /// the steps per rebuild inside it are the run's own interval.
    #[test]
    fn window_ends_on_a_rebuild() {
        let lc = load_with_requirements(&case_text(2, 20, None, false), None, &[]).unwrap();
        let mut sim = Sim::<D2>::new(&lc.case).unwrap();
        sim.evaluate(0.0).unwrap();
        // To the first rebuild after the start, then one interval alone (min 1 step).
        let r = sim.rebuilds;
        while sim.rebuilds == r {
            let dt = sim.compute_dt();
            sim.advance(dt).unwrap();
        }
        let r = sim.rebuilds;
        let interval = timed_steps(&mut sim, 1).unwrap();
        assert_eq!(sim.rebuilds, r + 1, "one interval holds one rebuild");
        assert!(interval >= 2, "an interval of {interval} step(s)");
        // At least 2.5 intervals asked: three whole ones timed (within a step each, as the
        // flow's speed changes a little).
        let r = sim.rebuilds;
        let n = timed_steps(&mut sim, (5 * interval).div_ceil(2)).unwrap();
        assert_eq!(
            sim.rebuilds,
            r + 3,
            "{n} steps after an interval of {interval}"
        );
        assert!(
            n.abs_diff(3 * interval) <= 3,
            "{n} steps, interval {interval}"
        );
    }
}
