//! What a run measures: the diagnostics of a state ([`diagnostics`]), energy spectra
//! ([`spectrum`]), reference curves and the errors against them ([`reference`]), wall-normal
//! profiles of statistically steady flows ([`statistics`]), and the one fit they share.

pub mod diagnostics;
pub mod reference;
pub mod spectrum;
pub mod stability;
pub mod statistics;

/// Least-squares slope of `y` against `x`.
pub fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}
