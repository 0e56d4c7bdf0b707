//! SDK 0.2: one throwaway closure per need of the queued closures, each run through the host
//! in-process (linked, not dlopened), each proving the need is met: a two-stage pair closure
//! reading a neighbour's stage-1 value (δ-LES-SPH's δu_j, SPS's τ_j), a closure replacing the
//! host's continuity term, the init and post-integration hooks (k–ε's k₀, ε₀ and floors; GLM's
//! Wiener increment), a global reduction (δ-LES-SPH's U_max), and the soundness checks
//! (field index and kind, undeclared phases).

use crate::util::*;
use tsph::sim::Sim;
use tsph_sdk::prelude::*;
use tsph_sdk::{ReduceOp, Reduction, VersionOf, D2};

fn case_text(extra: &str) -> String {
    small_tgv2d(extra)
}

/// Builds a 2D Sim of `small_tgv2d(extra)` with closure `C` attached (default parameters).
fn sim_with<C: Closure + VersionOf>(extra: &str) -> Result<Sim<D2>, String> {
    let lc = tsph::case::load_str(&case_text(extra), std::path::Path::new("t.toml"), &[])?;
    let mut sim = Sim::<D2>::new(&lc.case)?;
    let p = tsph::closures::Plugin::from_module(tsph_sdk::module_for::<C>(), None)?;
    let inst = p.create(&toml::Table::new(), &sim.scene)?;
    sim.attach(inst)?;
    Ok(sim)
}

macro_rules! version {
    ($t:ty) => {
        impl VersionOf for $t {
            const VERSION: &'static str = "0.0.0";
        }
    };
}

#[derive(Default, Serialize, Deserialize)]
struct NoParams {}

/// Stage 0 counts each particle's neighbours inside the support (W > 0) into field 0; stage 1
/// sums the neighbours' stage-0 counts into field 1.
struct TwoStage;
version!(TwoStage);
impl Closure for TwoStage {
    type Params = NoParams;
    const NAME: &'static str = "two_stage";
    const DESCRIPTION: &'static str = "test: stage 1 reads a neighbour's stage-0 value";
    const REFERENCE: &'static str = "-";
    const HAS_PAIR: bool = true;
    fn new(_: NoParams, _: &Scene) -> Result<Self, String> {
        Ok(TwoStage)
    }
    fn spec(&self) -> Spec {
        Spec {
            fields: vec![
                FieldDecl::computed("count", FieldKind::Scalar, "-"),
                FieldDecl::computed("sum_of_counts", FieldKind::Scalar, "-"),
            ],
            pair_stages: 2,
            ..Spec::default()
        }
    }
    fn pair<D: Dim>(&self, i: &Particle<'_, D>, j: &Particle<'_, D>, p: &Pair<D>, o: &mut Out<D>) {
        if p.w <= 0.0 {
            return;
        }
        if i.stage() == 0 {
            o.add(0, 1.0);
        } else {
            o.add(1, j.field(0));
        }
    }
}

/// Catches: stages not run in order, or a stage reading the neighbours' values of the previous
/// evaluation (or its own partial sums) instead of the completed earlier stage.
#[test]
fn a_later_pair_stage_reads_a_neighbours_earlier_stage_value() {
    let mut sim = sim_with::<TwoStage>("").unwrap();
    // Computed fields carry over between evaluations; zero them so the sums are this one's.
    for f in sim.fields.iter_mut() {
        f.iter_mut().for_each(|x| *x = 0.0);
    }
    sim.evaluate(0.0).unwrap();
    let nb = &sim.nb;
    let inside = |k: usize| nb.geom[k * 5 + 3] > 0.0;
    let n = sim.n();
    let count: Vec<f64> = (0..n)
        .map(|i| {
            (nb.astart[i]..nb.aend[i])
                .filter(|&k| inside(k as usize))
                .count() as f64
        })
        .collect();
    assert!(count.iter().all(|&c| c > 10.0));
    assert_eq!(sim.fields[0], count);
    for i in 0..n {
        let expect: f64 = (nb.astart[i]..nb.aend[i])
            .filter(|&k| inside(k as usize))
            .map(|k| count[nb.aj[k as usize] as usize])
            .sum();
        assert_eq!(sim.fields[1][i], expect, "particle {i}");
    }
}

/// Switches the host's continuity off and writes no density rate.
struct NoContinuity;
version!(NoContinuity);
impl Closure for NoContinuity {
    type Params = NoParams;
    const NAME: &'static str = "no_continuity";
    const DESCRIPTION: &'static str = "test: replaces continuity with nothing";
    const REFERENCE: &'static str = "-";
    fn new(_: NoParams, _: &Scene) -> Result<Self, String> {
        Ok(NoContinuity)
    }
    fn spec(&self) -> Spec {
        Spec {
            host_terms: HostTerms {
                continuity: false,
                density_diffusion: false,
                ..HostTerms::default()
            },
            ..Spec::default()
        }
    }
}

/// With continuity and density diffusion replaced (by nothing), every density stays exactly at
/// its initial value while the flow moves; the host's own run changes them. Catches: a term
/// switch that is ignored.
#[test]
fn a_closure_can_replace_the_hosts_continuity() {
    let mut sim = sim_with::<NoContinuity>("").unwrap();
    // Particles are re-sorted by cell: compare by id.
    let by_id = |sim: &Sim<D2>| {
        let mut v: Vec<(u64, f64)> = sim
            .id
            .iter()
            .copied()
            .zip(sim.rho.iter().copied())
            .collect();
        v.sort_by_key(|x| x.0);
        v
    };
    let rho0 = by_id(&sim);
    sim.evaluate(0.0).unwrap();
    for _ in 0..20 {
        let dt = sim.compute_dt();
        sim.advance(dt).unwrap();
    }
    let changed = by_id(&sim)
        .iter()
        .zip(&rho0)
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(changed, 0, "{changed} densities changed");
    let lc = tsph::case::load_str(&case_text(""), std::path::Path::new("t.toml"), &[]).unwrap();
    let mut plain = Sim::<D2>::new(&lc.case).unwrap();
    plain.evaluate(0.0).unwrap();
    let dt = plain.compute_dt();
    plain.advance(dt).unwrap();
    let changed = by_id(&plain)
        .iter()
        .zip(&rho0)
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > 100,
        "the host's own continuity changed only {changed} densities"
    );
}

/// init: an integrated field starts at the particle id; step: it is clipped at 10 and every
/// particle gets Δv = (1e-3, 0) after each step.
struct Hooks;
version!(Hooks);
impl Closure for Hooks {
    type Params = NoParams;
    const NAME: &'static str = "hooks";
    const DESCRIPTION: &'static str = "test: init and post-integration hooks";
    const REFERENCE: &'static str = "-";
    const HAS_INIT: bool = true;
    const HAS_STEP: bool = true;
    fn new(_: NoParams, _: &Scene) -> Result<Self, String> {
        Ok(Hooks)
    }
    fn spec(&self) -> Spec {
        Spec {
            fields: vec![FieldDecl::integrated("tag", FieldKind::Scalar, "-", -1.0)],
            ..Spec::default()
        }
    }
    fn init<D: Dim>(&self, i: &Particle<'_, D>, o: &mut Out<D>) {
        assert_eq!(
            o.get(0),
            -1.0,
            "init starts from the declared initial value"
        );
        o.set(0, i.id() as f64);
    }
    fn step<D: Dim>(&self, i: &Particle<'_, D>, o: &mut Out<D>) {
        let _ = i;
        o.set(0, o.get(0).min(10.0));
        let mut dv = D::V::ZERO;
        dv.set(0, 1e-3);
        o.acc = dv;
    }
}

/// Catches: init not run (or run again on later evaluations), step not run after every step,
/// its field values ignored, or its Δv applied as an acceleration (scaled by dt).
#[test]
fn init_and_post_integration_hooks_run_once_each_where_documented() {
    let mut sim = sim_with::<Hooks>("").unwrap();
    sim.evaluate(0.0).unwrap();
    let ids: Vec<f64> = sim.id.iter().map(|&i| i as f64).collect();
    assert_eq!(sim.fields[0], ids);
    let p0: f64 = sim.vel.iter().zip(&sim.mass).map(|(v, m)| m * v.x).sum();
    let steps = 7;
    for _ in 0..steps {
        let dt = sim.compute_dt();
        sim.advance(dt).unwrap();
    }
    let clipped: Vec<f64> = sim.id.iter().map(|&i| (i as f64).min(10.0)).collect();
    assert_eq!(sim.fields[0], clipped);
    let p1: f64 = sim.vel.iter().zip(&sim.mass).map(|(v, m)| m * v.x).sum();
    let mass: f64 = sim.mass.iter().sum();
    let gained = (p1 - p0) / mass;
    assert!(
        (gained - steps as f64 * 1e-3).abs() < 1e-12,
        "Δu = {gained}"
    );
}

/// Field 0 = |u| in `pre`; field 1 = max over all particles of field 0, read in `post`.
struct MaxSpeed;
version!(MaxSpeed);
impl Closure for MaxSpeed {
    type Params = NoParams;
    const NAME: &'static str = "max_speed";
    const DESCRIPTION: &'static str = "test: a global reduction";
    const REFERENCE: &'static str = "-";
    const HAS_PRE: bool = true;
    const HAS_POST: bool = true;
    fn new(_: NoParams, _: &Scene) -> Result<Self, String> {
        Ok(MaxSpeed)
    }
    fn spec(&self) -> Spec {
        Spec {
            fields: vec![
                FieldDecl::computed("speed", FieldKind::Scalar, "m/s"),
                FieldDecl::computed("max_speed", FieldKind::Scalar, "m/s"),
            ],
            reductions: vec![Reduction {
                field: 0,
                op: ReduceOp::Max,
            }],
            ..Spec::default()
        }
    }
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, o: &mut Out<D>) {
        o.set(0, i.vel().norm());
    }
    fn post<D: Dim>(&self, i: &Particle<'_, D>, o: &mut Out<D>) {
        o.set(1, i.reduction(0));
    }
}

/// Catches: a reduction computed before the phase that writes its field, or per chunk.
#[test]
fn a_declared_reduction_is_the_global_value_in_later_phases() {
    let mut sim = sim_with::<MaxSpeed>("").unwrap();
    sim.evaluate(0.0).unwrap();
    let max = sim.vel.iter().map(|v| v.length()).fold(0.0, f64::max);
    assert!(max > 0.5);
    assert!(sim.fields[1].iter().all(|&x| x == max), "{max}");
}

/// Writes a vector into scalar field 0 (a kind error), or field 3 of 1 (an index error).
#[derive(Default, Serialize, Deserialize)]
struct BadParams {
    index: bool,
}
struct BadField {
    index: bool,
}
version!(BadField);
impl Closure for BadField {
    type Params = BadParams;
    const NAME: &'static str = "bad_field";
    const DESCRIPTION: &'static str = "test: field misuse";
    const REFERENCE: &'static str = "-";
    const HAS_PRE: bool = true;
    fn new(p: BadParams, _: &Scene) -> Result<Self, String> {
        Ok(BadField { index: p.index })
    }
    fn spec(&self) -> Spec {
        Spec {
            fields: vec![FieldDecl::computed("x", FieldKind::Scalar, "-")],
            ..Spec::default()
        }
    }
    fn pre<D: Dim>(&self, i: &Particle<'_, D>, o: &mut Out<D>) {
        if self.index {
            o.set(3, 1.0);
        } else {
            o.set_vec(0, i.vel());
        }
    }
}

/// Implements `post` but does not declare it.
struct Undeclared;
version!(Undeclared);
impl Closure for Undeclared {
    type Params = NoParams;
    const NAME: &'static str = "undeclared";
    const DESCRIPTION: &'static str = "test: a phase implemented but not declared";
    const REFERENCE: &'static str = "-";
    fn new(_: NoParams, _: &Scene) -> Result<Self, String> {
        Ok(Undeclared)
    }
    fn spec(&self) -> Spec {
        Spec::default()
    }
    fn post<D: Dim>(&self, _: &Particle<'_, D>, o: &mut Out<D>) {
        o.acc = D::V::ZERO;
    }
}

/// Declares `pre` but does not implement it.
struct DeclaredOnly;
version!(DeclaredOnly);
impl Closure for DeclaredOnly {
    type Params = NoParams;
    const NAME: &'static str = "declared_only";
    const DESCRIPTION: &'static str = "test: a phase declared but not implemented";
    const REFERENCE: &'static str = "-";
    const HAS_PRE: bool = true;
    fn new(_: NoParams, _: &Scene) -> Result<Self, String> {
        Ok(DeclaredOnly)
    }
    fn spec(&self) -> Spec {
        Spec::default()
    }
}

/// Field misuse is an error naming the field (the run stops with it), never a write out of
/// bounds; a phase implemented but not declared, or declared but not implemented, is refused
/// when the closure is created.
#[test]
fn field_misuse_and_undeclared_phases_are_errors() {
    for (params, expect) in [
        ("", "is a Scalar field"),
        ("index = true", "field 3 does not exist"),
    ] {
        let lc = tsph::case::load_str(&case_text(""), std::path::Path::new("t.toml"), &[]).unwrap();
        let mut sim = Sim::<D2>::new(&lc.case).unwrap();
        let p =
            tsph::closures::Plugin::from_module(tsph_sdk::module_for::<BadField>(), None).unwrap();
        let e = p
            .create(&toml::from_str(params).unwrap(), &sim.scene)
            .map(|inst| sim.attach(inst))
            .err()
            .unwrap_or_else(|| sim.evaluate(0.0).unwrap_err());
        assert!(e.contains(expect), "{params}: {e}");
    }
    for (module, expect) in [
        (
            tsph_sdk::module_for::<Undeclared>(),
            "`post` is implemented but `HAS_POST` is false",
        ),
        (
            tsph_sdk::module_for::<DeclaredOnly>(),
            "`HAS_PRE` is true but `pre` is not implemented",
        ),
    ] {
        let p = tsph::closures::Plugin::from_module(module, None).unwrap();
        let scene = tsph_sdk::Scene {
            dim: 2,
            dx: 0.04,
            ..Default::default()
        };
        let e = p
            .create(&toml::Table::new(), &scene)
            .err()
            .expect("refused");
        assert!(e.contains(expect), "{e}");
    }
}

/// A deliberately broken pair term, `a_i += W_ij u_j`: neither antisymmetric nor Galilean.
struct Broken;
version!(Broken);
impl Closure for Broken {
    type Params = NoParams;
    const NAME: &'static str = "broken";
    const DESCRIPTION: &'static str = "test: what the conformance kit must catch";
    const REFERENCE: &'static str = "-";
    const HAS_PAIR: bool = true;
    fn new(_: NoParams, _: &Scene) -> Result<Self, String> {
        Ok(Broken)
    }
    fn spec(&self) -> Spec {
        Spec::default()
    }
    fn pair<D: Dim>(&self, _: &Particle<'_, D>, j: &Particle<'_, D>, p: &Pair<D>, o: &mut Out<D>) {
        o.acc += j.vel() * p.w;
    }
}

/// The conformance kit can fail: on a closure that breaks Newton's third law and Galilean
/// invariance it reports both defects as O(1).
#[test]
fn conformance_kit_catches_a_broken_pair_term() {
    use tsph_sdk::conformance as cf;
    let obj = tsph_sdk::create::<Broken>("", &cf::scene_json::<D2>(10)).unwrap();
    let cloud = cf::cloud::<D2>(10, 3);
    assert!(cf::pair_momentum(&obj, &cloud).unwrap() > 0.01);
    assert!(cf::galilean(&obj, &cloud).unwrap() > 0.01);
    assert!(cf::chunking(&obj, &cloud).unwrap());
}
