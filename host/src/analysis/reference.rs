//! Reference time series (DNS dissipation curves) and the errors of a run against them.
//!
//! Files are read as they are distributed (`reference/README.md`): lines starting with
//! `#` or `%` and lines that are not all numbers (CSV headers) are skipped; columns are separated
//! by whitespace or commas. The case names the time and dissipation columns (0-based).

use std::path::Path;

/// A reference curve ε(t).
#[derive(Clone, Debug)]
pub struct Curve {
    /// Times, ascending.
    pub t: Vec<f64>,
    /// Values.
    pub y: Vec<f64>,
}

impl Curve {
    /// Reads columns `tc` and `yc` of a reference file.
    pub fn read(path: &Path, tc: usize, yc: usize) -> Result<Curve, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read reference file {}: {e}", path.display()))?;
        let (mut t, mut y) = (Vec::new(), Vec::new());
        for line in text.lines() {
            let l = line.trim();
            if l.is_empty() || l.starts_with('#') || l.starts_with('%') {
                continue;
            }
            let vals: Result<Vec<f64>, _> = l
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .map(|s| s.parse::<f64>())
                .collect();
            let Ok(vals) = vals else { continue };
            if vals.len() <= tc.max(yc) {
                return Err(format!(
                    "{}: a row has {} columns, the case asks for column {}",
                    path.display(),
                    vals.len(),
                    tc.max(yc)
                ));
            }
            t.push(vals[tc]);
            y.push(vals[yc]);
        }
        if t.len() < 2 || t.windows(2).any(|w| !(w[1] > w[0])) {
            return Err(format!(
                "{}: need at least two rows with increasing time in column {tc}",
                path.display()
            ));
        }
        Ok(Curve { t, y })
    }

    /// Linear interpolation (None outside the curve's range).
    pub fn at(&self, t: f64) -> Option<f64> {
        if t < self.t[0] || t > *self.t.last().unwrap() {
            return None;
        }
        let k = self
            .t
            .partition_point(|&x| x <= t)
            .clamp(1, self.t.len() - 1);
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let w = (t - t0) / (t1 - t0);
        Some(self.y[k - 1] * (1.0 - w) + self.y[k] * w)
    }

    /// Maximum and its time, over `[a, b]`.
    pub fn peak(&self, a: f64, b: f64) -> (f64, f64) {
        let mut best = (f64::NEG_INFINITY, 0.0);
        for (t, y) in self.t.iter().zip(&self.y) {
            if *t >= a && *t <= b && *y > best.0 {
                best = (*y, *t);
            }
        }
        best
    }
}

/// Errors of a run's ε(t) against a reference: relative L2 over the run's span (trapezoidal in
/// time, at the run's output times), relative error of the peak and absolute error of its time.
pub fn dissipation_errors(t: &[f64], eps: &[f64], reference: &Curve) -> Option<(f64, f64, f64)> {
    let pts: Vec<(f64, f64, f64)> = t
        .iter()
        .zip(eps)
        .filter_map(|(&t, &e)| reference.at(t).map(|r| (t, e, r)))
        .filter(|p| p.1.is_finite())
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let (mut num, mut den) = (0.0, 0.0);
    for w in pts.windows(2) {
        let dt = w[1].0 - w[0].0;
        num += 0.5 * dt * ((w[0].1 - w[0].2).powi(2) + (w[1].1 - w[1].2).powi(2));
        den += 0.5 * dt * (w[0].2.powi(2) + w[1].2.powi(2));
    }
    let (a, b) = (pts[0].0, pts.last().unwrap().0);
    let (rp, rt) = reference.peak(a, b);
    let (mut sp, mut st) = (f64::NEG_INFINITY, 0.0);
    for p in &pts {
        if p.1 > sp {
            sp = p.1;
            st = p.0;
        }
    }
    Some(((num / den).sqrt(), sp / rp - 1.0, st - rt))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../reference/tgv3d")
    }

    /// The Re = 1600 spectral DNS as documented in its README: ε(0) = 4.6875e-4, peak 0.012858 at
    /// t = 8.97; and the Incompact3d file agrees on the peak to 0.02 %.
    #[test]
    fn reads_the_dns_files_as_documented() {
        // The repository ships the file (reference/); a missing one is a failure, not a skip.
        let p = shared().join("spectral_Re1600_512.gdiag");
        let c = Curve::read(&p, 0, 2).unwrap();
        assert!((c.y[0] - 4.6875e-4).abs() < 1e-7, "{}", c.y[0]);
        let (peak, tp) = c.peak(0.0, 20.0);
        assert!(
            (peak - 0.012858).abs() < 2e-6 && (tp - 8.97).abs() < 0.011,
            "{peak} at {tp}"
        );
        let i = Curve::read(&shared().join("incompact3d_TGV_Re1600.dat"), 0, 2).unwrap();
        let (pi, _) = i.peak(0.0, 20.0);
        assert!((pi / peak - 1.0).abs() < 5e-4);
        // Self-comparison gives zero error.
        let (l2, pe, te) = dissipation_errors(&c.t, &c.y, &c).unwrap();
        assert!(l2 < 1e-14 && pe.abs() < 1e-14 && te.abs() < 1e-14);
        // A curve 10 % too high has L2 and peak errors of 10 %.
        let high: Vec<f64> = c.y.iter().map(|y| 1.1 * y).collect();
        let (l2, pe, _) = dissipation_errors(&c.t, &high, &c).unwrap();
        assert!((l2 - 0.1).abs() < 1e-12 && (pe - 0.1).abs() < 1e-12);
    }
}
