//! Test fixture closure: misbehaves on request, so the host's containment of plugin faults can be
//! tested end to end through the real ABI. It adds no physics when `fault = "none"`.
//!
//! | key        | default  | meaning                                                          |
//! |------------|----------|------------------------------------------------------------------|
//! | `fault`    | "none"   | none, panic_create, panic_pre, panic_pair, panic_post, nan, zero_dt, negative_dt |
//! | `at_step`  | 0        | first step at which a run-time fault fires                        |
//! | `require`  | "none"   | none, summation, linear_eos, dim3: a requirement to declare       |
//!
//! ```toml
//! [closure]
//! name = "faulty"
//! [closure.params]
//! fault = "panic_pair"
//! ```

use tsph_sdk::prelude::*;

/// Parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// Which fault.
    pub fault: String,
    /// First step at which it fires.
    pub at_step: u64,
    /// Requirement to declare.
    pub require: String,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            fault: "none".into(),
            at_step: 0,
            require: "none".into(),
        }
    }
}

/// The fixture.
pub struct Faulty {
    p: Params,
}

impl Faulty {
    fn fires(&self, what: &str, step: u64) -> bool {
        self.p.fault == what && step >= self.p.at_step
    }
}

impl Closure for Faulty {
    type Params = Params;
    const NAME: &'static str = "faulty";
    const DESCRIPTION: &'static str = "Test fixture that fails on request";
    const REFERENCE: &'static str = "none (test fixture)";
    const HAS_PRE: bool = true;
    const HAS_PAIR: bool = true;
    const HAS_POST: bool = true;
    const HAS_DT: bool = true;

    fn param_docs() -> Vec<ParamDoc> {
        vec![
            ParamDoc::new(
                "fault",
                "-",
                "none, panic_create, panic_pre, panic_pair, panic_post, nan, zero_dt, negative_dt",
            ),
            ParamDoc::new("at_step", "-", "first step at which a run-time fault fires"),
            ParamDoc::new("require", "-", "none, summation, linear_eos, dim3"),
        ]
    }

    fn new(p: Params, _scene: &Scene) -> Result<Self, String> {
        const FAULTS: [&str; 8] = [
            "none",
            "panic_create",
            "panic_pre",
            "panic_pair",
            "panic_post",
            "nan",
            "zero_dt",
            "negative_dt",
        ];
        if !FAULTS.contains(&p.fault.as_str()) {
            return Err(format!(
                "fault must be one of {FAULTS:?}, got \"{}\"",
                p.fault
            ));
        }
        if p.fault == "panic_create" {
            panic!("deliberate panic in create");
        }
        Ok(Faulty { p })
    }

    fn spec(&self) -> Spec {
        let requires = match self.p.require.as_str() {
            "summation" => Requires {
                summation_density: true,
                ..Requires::default()
            },
            "linear_eos" => Requires {
                linear_eos: true,
                ..Requires::default()
            },
            "dim3" => Requires {
                dims: vec![3],
                ..Requires::default()
            },
            _ => Requires::default(),
        };
        Spec {
            requires,
            fields: vec![FieldDecl::computed("faulty_marker", FieldKind::Scalar, "-")],
            ..Spec::default()
        }
    }

    fn pre<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        if self.fires("panic_pre", i.step()) {
            panic!("deliberate panic in pre at particle {}", i.id());
        }
        out.set(0, 1.0);
    }

    fn pair<D: Dim>(
        &self,
        i: &Particle<'_, D>,
        _j: &Particle<'_, D>,
        _pair: &Pair<D>,
        out: &mut Out<D>,
    ) {
        if self.fires("panic_pair", i.step()) {
            panic!("deliberate panic in pair");
        }
        let _ = out;
    }

    fn post<D: Dim>(&self, i: &Particle<'_, D>, out: &mut Out<D>) {
        if self.fires("panic_post", i.step()) {
            panic!("deliberate panic in post");
        }
        if self.fires("nan", i.step()) && i.id() == 7 {
            out.acc = out.acc + D::V::ZERO * f64::NAN;
            out.drho = f64::NAN;
        }
    }

    fn dt_max<D: Dim>(&self, i: &Particle<'_, D>) -> f64 {
        if self.fires("zero_dt", i.step()) {
            0.0
        } else if self.fires("negative_dt", i.step()) {
            -1.0
        } else {
            f64::INFINITY
        }
    }
}

tsph_sdk::export_closure!(Faulty);
