//! `tsph`: the command line. Parses arguments and calls the library; no physics here.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use tsph::closures::{Plugin, SearchPath};
use tsph::{RunError, RunOptions};

#[derive(Parser)]
#[command(
    name = "tsph",
    version,
    about = "SPH solver for comparing turbulence closures"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// What `compare` and `sweep` do with earlier runs, and when a run counts as accurate.
#[derive(Args)]
struct BatchArgs {
    /// Reuse variants whose folder under --out already holds a complete run of the same
    /// effective case (other runs are made again).
    #[arg(long)]
    resume: bool,
    /// Overwrite earlier runs under --out.
    #[arg(long)]
    force: bool,
    /// A complete run with |error| above this is `wrong` in the verdict column.
    #[arg(long, default_value_t = 0.1)]
    tolerance: f64,
}

impl BatchArgs {
    fn batch(&self) -> tsph::report::compare::Batch {
        tsph::report::compare::Batch {
            force: self.force,
            resume: self.resume,
            tolerance: self.tolerance,
        }
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a case.
    Run {
        /// Case file (TOML); not needed with --restart.
        #[arg(required_unless_present = "restart")]
        case: Option<PathBuf>,
        /// Continue the run whose output folder is DIR from its latest checkpoint (`--set t_end=…`
        /// extends it).
        #[arg(long, value_name = "DIR")]
        restart: Option<PathBuf>,
        /// Output folder (default: out/<case name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a case key: --set resolution=100 --set sph.c0=20.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Extra folder to search for closure plugins.
        #[arg(long = "plugin-dir")]
        plugin_dirs: Vec<PathBuf>,
        /// Overwrite an earlier run's output folder.
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Validate a case (keys, plugin, parameters, requirements) without running it.
    Check {
        /// Case file.
        case: PathBuf,
        /// Override a case key.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Extra plugin folder.
        #[arg(long = "plugin-dir")]
        plugin_dirs: Vec<PathBuf>,
    },
    /// Run one case once per closure (same particles, seed and settings) and compare them.
    Compare {
        /// Case file.
        case: PathBuf,
        /// Closure to compare (`none` for standard SPH; `name:key=value,...` for a parameter variant); repeat.
        #[arg(long = "closure", required = true)]
        closures: Vec<String>,
        /// Override a case key for every run.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Extra plugin folder.
        #[arg(long = "plugin-dir")]
        plugin_dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        batch: BatchArgs,
    },
    /// Tabulate and plot finished run folders together (any cases, settings or closures), as `compare` does.
    Collect {
        /// Run folder, optionally `=LABEL` (default label: the folder's name); repeat.
        #[arg(required = true, value_name = "RUN[=LABEL]")]
        runs: Vec<String>,
        /// Output folder for compare.csv, compare.md and the plots.
        #[arg(long)]
        out: PathBuf,
        /// Overwrite earlier tables in the output folder.
        #[arg(long)]
        force: bool,
        /// A complete run whose |error| exceeds this is marked `wrong`.
        #[arg(long, default_value_t = 0.1)]
        tolerance: f64,
    },
    /// Refit the last spectrum of finished run folders over one wavenumber band (to compare runs
    /// whose own fits, k up to N/4, cover different bands).
    Slope {
        /// Run folder, optionally `=LABEL` (default label: the folder's name); repeat.
        #[arg(required = true, value_name = "RUN[=LABEL]")]
        runs: Vec<String>,
        /// The band, `K_MIN-K_MAX` (integer wavenumbers, both included).
        #[arg(long, value_name = "K_MIN-K_MAX", value_parser = parse_band)]
        k: (usize, usize),
        /// CSV to write (label, t, band, slope, and the run's own band and slope).
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the product of listed values (`--set resolution=25,50,100`) and tabulate error against cost.
    Sweep {
        /// Case file (its `[sweep] set = [...]` lists are included).
        case: PathBuf,
        /// Closures to sweep over (default: the case's own).
        #[arg(long = "closure")]
        closures: Vec<String>,
        /// `KEY=V1,V2,...`; repeat for a product.
        #[arg(long = "set", value_name = "KEY=V1,V2")]
        sets: Vec<String>,
        /// Extra plugin folder.
        #[arg(long = "plugin-dir")]
        plugin_dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        batch: BatchArgs,
    },
    /// List the closure plugins found on the search path.
    Plugins {
        /// Extra plugin folder.
        #[arg(long = "plugin-dir")]
        plugin_dirs: Vec<PathBuf>,
    },
    /// Measure throughput (particle-steps/s, pair interactions/s) on 1 and 2 threads.
    Bench {
        /// Multiply the step counts (1 = about a minute on 2 cores).
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
        /// Also load this closure (by name, default parameters, its requirements applied).
        #[arg(long)]
        closure: Option<String>,
        /// Time each configuration this many times and report the median.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Also write the rows and the machine description to this JSON file.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Extra plugin folder.
        #[arg(long = "plugin-dir")]
        plugin_dirs: Vec<PathBuf>,
        /// Plain WCSPH at about 10⁴, 10⁵ and 10⁶ particles (2D and 3D, two threads) instead:
        /// the cost per particle-step against N.
        #[arg(long)]
        scaling: bool,
        /// Override a key of every bench case: --set sph.pair_geometry=indices
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
}

/// The lowest and highest of a bench row's rounds (particle-steps/s), "min–max".
fn round_range(rounds: &[f64]) -> String {
    let lo = rounds.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = rounds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{lo:.2e}–{hi:.2e}")
}

fn fail(msg: &str, code: u8) -> ExitCode {
    eprintln!("tsph: error: {msg}");
    ExitCode::from(code)
}

fn main() -> ExitCode {
    // A host bug must not dump a backtrace on a user: one line, then exit code 101.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("tsph: internal error: {info}");
    }));
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Run {
            case,
            restart,
            out,
            sets,
            plugin_dirs,
            force,
            quiet,
        } => cmd_run(case, restart, out, sets, plugin_dirs, force, quiet),
        Cmd::Compare {
            case,
            closures,
            sets,
            plugin_dirs,
            out,
            batch,
        } => report(
            tsph::report::compare::compare(
                &case,
                &closures,
                &sets,
                &plugin_dirs,
                &out,
                &batch.batch(),
            ),
            &out,
            "compare.md",
        ),
        Cmd::Collect {
            runs,
            out,
            force,
            tolerance,
        } => {
            let batch = tsph::report::compare::Batch {
                force,
                resume: false,
                tolerance,
            };
            report(
                tsph::report::collect::collect(&runs, &out, &batch),
                &out,
                "compare.md",
            )
        }
        Cmd::Slope { runs, k, out } => match tsph::report::collect::refit_slopes(&runs, k, &out) {
            Ok(rows) => {
                for (label, slope) in rows {
                    let s =
                        slope.map_or("- (fewer than two points)".into(), |x| format!("{x:+.4}"));
                    println!("{label}: slope {s} over k = {}-{}", k.0, k.1);
                }
                eprintln!("tsph: slopes in {}", out.display());
                ExitCode::SUCCESS
            }
            Err(e) => fail(&e, 1),
        },
        Cmd::Sweep {
            case,
            closures,
            sets,
            plugin_dirs,
            out,
            batch,
        } => report(
            tsph::report::sweep::sweep(&case, &closures, &sets, &plugin_dirs, &out, &batch.batch()),
            &out,
            "sweep.md",
        ),
        Cmd::Check {
            case,
            sets,
            plugin_dirs,
        } => {
            let opts = RunOptions {
                sets,
                plugin_dirs,
                ..Default::default()
            };
            match tsph::check(&case, &opts) {
                Ok(s) => {
                    println!("{s}");
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e, 1),
            }
        }
        Cmd::Plugins { plugin_dirs } => cmd_plugins(plugin_dirs),
        Cmd::Bench {
            scale,
            closure,
            repeat,
            json,
            plugin_dirs,
            scaling,
            sets,
        } => cmd_bench(scale, closure, repeat, json, plugin_dirs, (scaling, sets)),
    }
}

/// `tsph run` (a case, or `--restart DIR`).
fn cmd_run(
    case: Option<PathBuf>,
    restart: Option<PathBuf>,
    out: Option<PathBuf>,
    sets: Vec<String>,
    plugin_dirs: Vec<PathBuf>,
    force: bool,
    quiet: bool,
) -> ExitCode {
    // Default folder: out/<case name> (the case's `name`, which defaults to the file
    // stem), as docs/case-format.md says; a restart goes to out/<folder>-restart.
    let name = match (&restart, &case) {
        (Some(dir), _) => dir
            .file_name()
            .map(|s| format!("{}-restart", s.to_string_lossy())),
        (None, Some(c)) => tsph::case::load(c, &sets).ok().map(|lc| lc.case.name),
        (None, None) => None,
    };
    let out =
        out.unwrap_or_else(|| PathBuf::from("out").join(name.unwrap_or_else(|| "run".into())));
    let opts = RunOptions {
        out: out.clone(),
        sets,
        plugin_dirs,
        force,
        progress: !quiet,
        linked: None,
        closure_override: None,
    };
    let result = match (&restart, &case) {
        (Some(dir), _) => tsph::restart(dir, &opts),
        (None, Some(case)) => tsph::run(case, &opts),
        (None, None) => return fail("give a case file or --restart DIR", 1),
    };
    match result {
        Ok(s) => {
            let e = s.to_json()["errors"].clone();
            eprintln!(
                "{}: {} particles, {} steps, {:.2} s, {:.3e} particle-steps/s{} -> {}",
                s.case,
                s.particles,
                s.steps,
                s.wall_seconds,
                s.particle_steps_per_second,
                if s.errors.is_empty() {
                    String::new()
                } else {
                    format!(", errors {e}")
                },
                out.display()
            );
            for w in &s.warnings {
                eprintln!("tsph: warning: {w}");
            }
            ExitCode::SUCCESS
        }
        Err(RunError::Input(e)) => fail(&e, 1),
        Err(RunError::Run(e)) if e.starts_with("interrupted") => fail(&e, 130),
        Err(RunError::Run(e)) => fail(
            &format!("{e} (outputs so far kept in {})", out.display()),
            2,
        ),
    }
}

/// `tsph plugins`.
fn cmd_plugins(plugin_dirs: Vec<PathBuf>) -> ExitCode {
    let search = SearchPath::new(None, &plugin_dirs);
    let found = search.list();
    if found.is_empty() {
        println!(
            "no plugins found; searched: {}",
            search
                .dirs
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    for (path, r) in found {
        match r {
            Ok(p) => print_plugin(&p, &path),
            Err(e) => println!("{}: {e}\n", path.display()),
        }
    }
    ExitCode::SUCCESS
}

/// `tsph bench`.
fn cmd_bench(
    scale: f64,
    closure: Option<String>,
    repeat: usize,
    json: Option<PathBuf>,
    plugin_dirs: Vec<PathBuf>,
    (scaling, sets): (bool, Vec<String>),
) -> ExitCode {
    let machine = tsph::bench::machine();
    let set_note: String = sets.iter().map(|s| format!("; --set {s}")).collect();
    println!("machine: {machine}; median of {repeat} timings each, in rounds{set_note}");
    let plugin = match &closure {
        Some(name) => {
            let search = SearchPath::new(None, &plugin_dirs);
            match search
                .find(&tsph::closures::library_file(name))
                .and_then(|p| Plugin::load(&p))
            {
                Ok(p) => Some(p),
                Err(e) => return fail(&e, 1),
            }
        }
        None => None,
    };
    println!(
        "{:<26} {:>3} {:>9} {:>16} {:>8} {:>14} {:>19} {:>14} {:>7} {:>6} {:>6}  {:>31} {:>7}",
        "case",
        "thr",
        "particles",
        "steps (rebuilds)",
        "wall s",
        "particle-st/s",
        "rounds: min–max",
        "pair-int/s",
        "nbrs",
        "passes",
        "nbr%",
        "ns/pair: nbrs derived force cl.",
        "B/part"
    );
    let r = tsph::bench::run(scale, repeat, (plugin.as_ref(), &sets), scaling, |r| {
        let c = &r.ns_per_pair;
        println!(
            "{:<26} {:>3} {:>9} {:>16} {:>8.3} {:>14.3e} {:>19} {:>14.3e} {:>7.1} {:>6} {:>5.0}%  {:>10.2} {:>6.2} {:>6.2} {:>6.2} {:>7.0}{}",
            r.case,
            r.threads,
            r.particles,
            // The window's steps and the list rebuilds in it (whole rebuild intervals).
            format!("{} ({})", r.steps, r.rebuilds),
            r.seconds,
            r.particle_steps_per_second,
            round_range(&r.round_rates),
            r.pair_interactions_per_second,
            r.neighbours_per_particle,
            r.passes,
            100.0 * r.neighbour_share,
            c.neighbours,
            c.derived,
            c.forces,
            c.closure,
            r.bytes_per_particle,
            match (r.geometry.as_str(), r.fused_derived) {
                ("computed", _) => " (geometry computed)",
                ("indexed", true) => " (geometry indexed, derived fused into it)",
                ("indexed", false) => " (geometry indexed)",
                ("indices", true) => " (geometry indices only, derived fused into it)",
                ("indices", false) => " (geometry indices only)",
                (_, true) => " (derived fused into geometry)",
                _ => "",
            }
        );
    });
    match r {
        Ok(rows) => {
            let roofline = if scaling || closure.is_some() {
                serde_json::Value::Null
            } else {
                match tsph::bench::roofline(&rows) {
                    Ok(v) => {
                        print_roofline(&v);
                        v
                    }
                    Err(e) => return fail(&e, 1),
                }
            };
            if let Some(path) = json {
                let v = serde_json::json!({"machine": machine, "scale": scale, "repeat": repeat, "rounds": true, "closure": closure, "scaling": scaling, "rows": rows, "roofline": roofline});
                let text = serde_json::to_string_pretty(&v).unwrap_or_default();
                if let Err(e) = tsph::io::write_atomic(&path, text.as_bytes()) {
                    return fail(&e, 1);
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => fail(&e, 1),
    }
}

/// The roofline table of `tsph bench` (see `tsph::roofline`).
fn print_roofline(v: &serde_json::Value) {
    let m = &v["machine"];
    let f = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
    println!(
        "roofline (2 threads): triad {:.1} / {:.1} / {:.1} GB/s (1 MiB / 64 MiB / 1.5 GiB), {:.2} Gflop/s ({} lanes), {:.2} G sqrt-or-div/s",
        f("bandwidth_small") / 1e9,
        f("bandwidth_medium") / 1e9,
        f("bandwidth_large") / 1e9,
        f("flops") / 1e9,
        f("lanes"),
        f("divsqrt") / 1e9
    );
    if f("flops_avx512") > 0.0 {
        println!(
            "  (AVX-512: {:.2} Gflop/s in 8 lanes, the 3D force loop's rate where it runs them)",
            f("flops_avx512") / 1e9
        );
    }
    println!(
        "{:<26} {:<9} {:>7} {:>7} {:>7} {:>10} {:>11} {:>9} {:>8} {:>9} {:>7} {:>10} {:>7}",
        "case",
        "pass",
        "B/pair",
        "flop",
        "√,÷",
        "memory ns",
        "compute ns",
        "limit ns",
        "bound",
        "measured",
        "ratio",
        "scalar ns",
        "ratio"
    );
    for c in v["cases"].as_array().into_iter().flatten() {
        for p in c["passes"].as_array().into_iter().flatten() {
            let g = |k: &str| p[k].as_f64().unwrap_or(f64::NAN);
            let md = |k: &str| p["model"][k].as_f64().unwrap_or(f64::NAN);
            println!(
                "{:<26} {:<9} {:>7.1} {:>7.1} {:>7.2} {:>10.2} {:>11.2} {:>9.2} {:>8} {:>9.2} {:>6.1}× {:>10.2} {:>6.2}×",
                c["case"].as_str().unwrap_or(""),
                p["pass"].as_str().unwrap_or(""),
                md("bytes"),
                md("flops"),
                md("divsqrt"),
                g("memory_ns"),
                g("compute_ns"),
                g("limit_ns"),
                p["bound"].as_str().unwrap_or(""),
                g("measured_ns"),
                g("ratio"),
                g("scalar_limit_ns"),
                g("scalar_ratio")
            );
        }
    }
}

/// `K_MIN-K_MAX` of `tsph slope --k`.
fn parse_band(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("expected K_MIN-K_MAX (e.g. 7-16), got `{s}`");
    let (a, b) = s.split_once('-').ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

fn report(
    r: Result<Vec<tsph::report::compare::Row>, String>,
    out: &std::path::Path,
    table: &str,
) -> ExitCode {
    match r {
        Ok(rows) => {
            if let Ok(t) = std::fs::read_to_string(out.join(table)) {
                println!("{t}");
            }
            let bad = rows.iter().filter(|r| r.status != "complete").count();
            eprintln!(
                "tsph: {} runs, {bad} not complete; tables and plots in {}",
                rows.len(),
                out.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => fail(&e, 1),
    }
}

fn print_plugin(p: &Plugin, path: &std::path::Path) {
    let i = &p.info;
    println!("{} {} ({})", i.name, i.version, path.display());
    println!("  {}", i.description);
    println!("  reference: {}", i.reference);
    println!("  built against tsph-sdk {}", i.sdk_version);
    for par in &i.params {
        println!(
            "  param {:<28} default {:<10} [{}] {}",
            par.key, par.default, par.unit, par.description
        );
    }
    // Requirements, needs and fields come from an instance with default parameters.
    let scene = tsph_sdk::Scene {
        dim: 2,
        dx: 0.02,
        h: 0.02,
        support: 0.06,
        rho0: 1.0,
        c0: 10.0,
        nu: 0.01,
        gamma: 1.0,
        ..Default::default()
    };
    match p.create(&toml::Table::new(), &scene) {
        Ok(inst) => {
            let s = &inst.spec;
            let r = &s.requires;
            let mut req = Vec::new();
            if r.summation_density {
                req.push("sph.density = \"summation\"".to_string());
            }
            if r.linear_eos {
                req.push("eos.gamma = 1".to_string());
            }
            if r.no_background_pressure {
                req.push("eos.background_pressure = 0".to_string());
            }
            if !r.dims.is_empty() {
                req.push(format!("dimension in {:?}", r.dims));
            }
            println!(
                "  requires: {}",
                if req.is_empty() {
                    "nothing".into()
                } else {
                    req.join(", ")
                }
            );
            println!(
                "  reads: velocity gradient {:?}, smoothed velocity {}, its gradient {}, density gradient {}, wall distance {} (default parameters)",
                s.needs.velocity_gradient, s.needs.smoothed_velocity, s.needs.smoothed_velocity_gradient, s.needs.density_gradient, s.needs.wall_distance
            );
            let fields: Vec<String> = s
                .fields
                .iter()
                .map(|f| format!("{} [{}]", f.name, f.unit))
                .collect();
            println!(
                "  fields: {}{}",
                if s.eddy_viscosity {
                    "nu_t [m^2/s] "
                } else {
                    ""
                },
                fields.join(", ")
            );
            let off = s.host_terms.replaced();
            if !off.is_empty() {
                println!("  replaces the host's {}", off.join(", "));
            }
            if s.eddy_viscosity && !s.apply_eddy_viscosity {
                println!("  reports nu_t without adding it to the viscous operator");
            }
            println!("  pair stages per evaluation: {}", s.pair_stages);
            if let Some(f) = s.energy_field.and_then(|k| s.fields.get(k)) {
                println!(
                    "  energy: field `{}` is added to the kinetic energy (energy.csv model_energy)",
                    f.name
                );
            }
            for m in &s.monitors {
                println!("  monitor: energy.csv column closure_{}", m.name);
            }
        }
        Err(e) => println!("  (cannot create with default parameters: {e})"),
    }
    println!();
}
