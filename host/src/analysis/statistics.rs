//! Statistics of statistically steady wall-bounded flows: time- and plane-averaged profiles on
//! wall-normal bins, accumulated at every energy row from `statistics.start` to t_end, written
//! as `profiles.csv` (and `profiles.png`, U⁺(y⁺) with the flow's reference curves):
//!
//! ```text
//! U_α(y) = ⟨u_α⟩,  u'_αu'_β(y) = ⟨u_α u_β⟩ − U_α U_β,  k = ½ u'_αu'_α,  ν_t(y) = ⟨ν_t⟩
//! ```
//!
//! averages over the fluid particles of each bin and over the samples (each particle counts
//! once per sample, so the average is mass-weighted for equal masses). Wall units use the u_τ the
//! body force implies, u_τ² = g_x H/2 (the force balance of a channel of height H), with ν.

use crate::report::plot::{xy_plot, Series, Style};
use crate::sim::Sim;
use std::path::Path;
use tsph_sdk::{Dim, Vector};

/// Reads a profile file (whitespace-separated columns, `#` comments): (y⁺, U⁺) from the given
/// columns, sorted by y⁺.
pub fn read_profile(path: &Path, cols: [usize; 2]) -> Result<Vec<(f64, f64)>, String> {
    Ok(read_table(path, &cols)?
        .into_iter()
        .map(|r| (r[0], r[1]))
        .collect())
}

/// Reads the given columns of a whitespace-separated table (`#` comments), rows sorted by the
/// first column named; at least two rows.
pub fn read_table(path: &Path, cols: &[usize]) -> Result<Vec<Vec<f64>>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read reference profile {}: {e}", path.display()))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v: Vec<&str> = line.split_whitespace().collect();
        let get = |c: usize| -> Result<f64, String> {
            v.get(c).and_then(|x| x.parse::<f64>().ok()).ok_or(format!(
                "{}:{}: no number in column {c}",
                path.display(),
                n + 1
            ))
        };
        out.push(
            cols.iter()
                .map(|&c| get(c))
                .collect::<Result<Vec<f64>, String>>()?,
        );
    }
    if out.len() < 2 {
        return Err(format!("{}: fewer than two profile rows", path.display()));
    }
    out.sort_by(|a, b| a[0].total_cmp(&b[0]));
    Ok(out)
}

/// The Reynolds stresses `u'u'⁺, v'v'⁺, w'w'⁺, u'v'⁺` of the bins (`rows` of
/// [`Profiles::rows`], wall units with `u_tau`) against a table of rows `y⁺, uu, vv, ww, uv`
/// (MKM's `.reystress`, lower wall, where u'v' < 0): the relative L2 error of each component and
/// of the four together, over the bins whose y⁺ lies inside the table, and the bins compared.
/// Bins of the upper half are folded onto the lower wall: u'v' changes sign there.
pub fn stress_error(
    rows: &[[f64; 12]],
    table: &[Vec<f64>],
    height: f64,
    u_tau: f64,
) -> ([f64; 4], f64, usize) {
    let (mut num, mut den, mut n) = ([0.0; 4], [0.0; 4], 0);
    let col = |c: usize| -> Vec<(f64, f64)> { table.iter().map(|r| (r[0], r[c])).collect() };
    let refs: Vec<Vec<(f64, f64)>> = (1..5).map(col).collect();
    for r in rows {
        let sign = if r[0] > 0.5 * height { -1.0 } else { 1.0 };
        let ours = [r[4], r[5], r[6], sign * r[7]].map(|x| x / (u_tau * u_tau));
        let Some(theirs) = refs
            .iter()
            .map(|t| interp(t, r[1]))
            .collect::<Option<Vec<f64>>>()
        else {
            continue;
        };
        for c in 0..4 {
            num[c] += (ours[c] - theirs[c]).powi(2);
            den[c] += theirs[c] * theirs[c];
        }
        n += 1;
    }
    let each = [0, 1, 2, 3].map(|c| (num[c] / den[c]).sqrt());
    let all = (num.iter().sum::<f64>() / den.iter().sum::<f64>()).sqrt();
    (each, all, n)
}

/// Linear interpolation in a sorted table (None outside it).
fn interp(t: &[(f64, f64)], x: f64) -> Option<f64> {
    if x < t[0].0 || x > t[t.len() - 1].0 {
        return None;
    }
    let k = t.partition_point(|p| p.0 < x).clamp(1, t.len() - 1);
    let (a, b) = (t[k - 1], t[k]);
    Some(a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0))
}

/// Relative L2 error of U⁺ over the bins (`rows` of [`Profiles::rows`]) whose y⁺ lies inside the
/// reference table, and the number of bins compared.
pub fn reference_error(rows: &[[f64; 12]], reference: &[(f64, f64)]) -> (f64, usize) {
    let (mut num, mut den, mut n) = (0.0, 0.0, 0);
    for r in rows {
        if let Some(u) = interp(reference, r[1]) {
            num += (r[3] - u).powi(2);
            den += u * u;
            n += 1;
        }
    }
    ((num / den).sqrt(), n)
}

/// Sums per bin: count, Σu, Σv, Σw, Σuu, Σvv, Σww, Σuv, Σν_t, Σp.
const SUMS: usize = 10;

/// Profile accumulators.
#[derive(Clone, Debug)]
pub struct Profiles {
    /// Bins across the fluid region.
    pub bins: usize,
    /// Samples taken.
    pub samples: u64,
    sums: Vec<f64>,
}

impl Profiles {
    /// Empty accumulators on `bins` bins.
    pub fn new(bins: usize) -> Profiles {
        Profiles {
            bins,
            samples: 0,
            sums: vec![0.0; bins * SUMS],
        }
    }

    /// Adds one sample of the current state (fluid particles only).
    pub fn add<D: Dim>(&mut self, sim: &Sim<D>) {
        let Some(w) = sim.layout.walls else {
            return;
        };
        let (ax, off, height) = (w.spec.axis, w.offset, sim.layout.fluid_box[w.spec.axis]);
        for i in (0..sim.n()).filter(|&i| sim.is_fluid(i)) {
            let y = sim.grid.wrap(sim.pos[i]).get(ax) - off;
            let b = ((y / height * self.bins as f64).floor().max(0.0) as usize).min(self.bins - 1);
            let v = sim.vel[i];
            let c = |d: usize| if d < D::D { v.get(d) } else { 0.0 };
            let (u, vv, ww) = (c(0), c(1), c(2));
            let nu_t = sim.nu_t.get(i).copied().unwrap_or(0.0);
            let s = &mut self.sums[b * SUMS..(b + 1) * SUMS];
            let p = sim.p[i];
            for (k, x) in [1.0, u, vv, ww, u * u, vv * vv, ww * ww, u * vv, nu_t, p]
                .into_iter()
                .enumerate()
            {
                s[k] += x;
            }
        }
        self.samples += 1;
    }

    /// The accumulators as one flat array (checkpoints): samples, then the sums.
    pub fn to_array(&self) -> Vec<f64> {
        let mut a = vec![self.samples as f64];
        a.extend_from_slice(&self.sums);
        a
    }

    /// Restores [`Profiles::to_array`].
    pub fn from_array(bins: usize, a: &[f64]) -> Result<Profiles, String> {
        if a.len() != 1 + bins * SUMS {
            return Err(format!(
                "checkpoint array `statistics` has {} values, {bins} bins need {}",
                a.len(),
                1 + bins * SUMS
            ));
        }
        Ok(Profiles {
            bins,
            samples: a[0] as u64,
            sums: a[1..].to_vec(),
        })
    }

    /// Rows `y, y⁺, U, U⁺, uu, vv, ww, uv, k, ν_t, p, particle samples` (bins with no sample
    /// skipped).
    pub fn rows(&self, height: f64, u_tau: f64, nu: f64) -> Vec<[f64; 12]> {
        let mut out = Vec::new();
        for b in 0..self.bins {
            let s = &self.sums[b * SUMS..(b + 1) * SUMS];
            if s[0] == 0.0 {
                continue;
            }
            let m = |k: usize| s[k] / s[0];
            let (u, v, w) = (m(1), m(2), m(3));
            let (uu, vv, ww, uv) = (m(4) - u * u, m(5) - v * v, m(6) - w * w, m(7) - u * v);
            let y = (b as f64 + 0.5) / self.bins as f64 * height;
            // Wall units from the nearer wall.
            let yw = y.min(height - y);
            let yp = if nu > 0.0 { yw * u_tau / nu } else { f64::NAN };
            out.push([
                y,
                yp,
                u,
                u / u_tau,
                uu,
                vv,
                ww,
                uv,
                0.5 * (uu + vv + ww),
                m(8),
                m(9),
                s[0],
            ]);
        }
        out
    }

    /// Writes `profiles.csv` and `profiles.png` (U⁺ against y⁺ over the lower half, with the log
    /// law and the flow's reference profile where it has one).
    pub fn write(
        &self,
        dir: &Path,
        height: f64,
        u_tau: f64,
        nu: f64,
        reference: &[(String, Vec<(f64, f64)>)],
    ) -> Result<(), String> {
        let rows = self.rows(height, u_tau, nu);
        let mut s = String::from("y,y_plus,U,U_plus,uu,vv,ww,uv,k,nu_t,p,particle_samples\n");
        for r in &rows {
            let line: Vec<String> = r.iter().map(|x| format!("{x:.10e}")).collect();
            s.push_str(&line.join(","));
            s.push('\n');
        }
        crate::io::write_atomic(&dir.join("profiles.csv"), s.as_bytes())?;
        let lower: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r[0] <= 0.5 * height)
            .map(|r| (r[1], r[3]))
            .collect();
        let top = lower.iter().map(|p| p.0).fold(1.0, f64::max);
        let mut series = vec![Series {
            label: "tsph".into(),
            xy: lower,
            style: Style::Points,
        }];
        series.extend(wall_laws(top));
        for (label, xy) in reference {
            series.push(Series {
                label: label.clone(),
                xy: xy.iter().copied().filter(|p| p.0 > 0.0).collect(),
                style: Style::Line,
            });
        }
        xy_plot(
            &dir.join("profiles.png"),
            "mean velocity in wall units",
            "y+",
            "U+",
            &series,
            true,
            false,
        )
    }
}

/// The log law `ln(y⁺)/0.41 + 5.2` from y⁺ = 5 to `top` and the sublayer's `U⁺ = y⁺`, as the
/// profile plots draw them.
pub fn wall_laws(top: f64) -> Vec<Series> {
    let log: Vec<(f64, f64)> = (0..60)
        .map(|k| 10f64.powf(k as f64 / 59.0 * top.log10()))
        .filter(|&y| y >= 5.0)
        .map(|y| (y, y.ln() / 0.41 + 5.2))
        .collect();
    let sub: Vec<(f64, f64)> = [0.5, 1.0, 2.0, 5.0].iter().map(|&y| (y, y)).collect();
    vec![
        Series {
            label: "log law ln(y+)/0.41 + 5.2".into(),
            xy: log,
            style: Style::Line,
        },
        Series {
            label: "U+ = y+".into(),
            xy: sub,
            style: Style::Line,
        },
    ]
}

/// `stresses.png`: the Reynolds stresses in wall units over the lower half against y⁺ (−u'v'⁺
/// so that all four are positive), with a reference table's (`y⁺, uu, vv, ww, uv`) where given.
pub fn write_stress_plot(
    rows: &[[f64; 12]],
    dir: &Path,
    height: f64,
    u_tau: f64,
    reference: Option<&[Vec<f64>]>,
) -> Result<(), String> {
    let names = ["u'u'+", "v'v'+", "w'w'+", "-u'v'+"];
    let sign = [1.0, 1.0, 1.0, -1.0];
    let mut series = Vec::new();
    for c in 0..4 {
        series.push(Series {
            label: format!("tsph {}", names[c]),
            xy: rows
                .iter()
                .filter(|r| r[0] <= 0.5 * height)
                .map(|r| (r[1], sign[c] * r[4 + c] / (u_tau * u_tau)))
                .collect(),
            style: Style::Points,
        });
    }
    for (c, name) in names.iter().enumerate() {
        if let Some(t) = reference {
            series.push(Series {
                label: format!("DNS {name}"),
                xy: t
                    .iter()
                    .filter(|r| r[0] > 0.0)
                    .map(|r| (r[0], sign[c] * r[1 + c]))
                    .collect(),
                style: Style::Line,
            });
        }
    }
    xy_plot(
        &dir.join("stresses.png"),
        "Reynolds stresses in wall units",
        "y+",
        "stress / u_tau^2",
        &series,
        true,
        false,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped MKM Re_τ 180 profile reads as (y⁺, U⁺) with the sublayer U⁺ = y⁺ and the
    /// centreline U⁺ ≈ 18.3; a profile equal to the reference has zero error, one 10 % high has
    /// 10 %. Catches a column mix-up (y/h for y⁺) and an error normalised by the wrong norm.
    #[test]
    fn mkm_profile_and_its_error() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let t = read_profile(
            &root.join("reference/channel/mkm1999/chan180.means"),
            [1, 2],
        )
        .unwrap();
        assert!((interp(&t, 1.0).unwrap() - 1.0).abs() < 0.02);
        let uc = t.last().unwrap().1;
        assert!((18.0..18.6).contains(&uc), "U_c+ = {uc}");
        let rows = |f: f64| -> Vec<[f64; 12]> {
            [1.0, 10.0, 100.0]
                .iter()
                .map(|&y| {
                    let mut r = [0.0; 12];
                    r[1] = y;
                    r[3] = f * interp(&t, y).unwrap();
                    r
                })
                .collect()
        };
        assert_eq!(reference_error(&rows(1.0), &t), (0.0, 3));
        assert!((reference_error(&rows(1.1), &t).0 - 0.1).abs() < 1e-12);
        // The Reynolds stresses: MKM's own stresses on the lower wall and, folded, on the upper
        // (where u'v' changes sign) give zero error; doubling u'u' alone gives its own error 1
        // and a total between; a u'v' not folded on the upper half is 100 % off there.
        let st = read_table(
            &root.join("reference/channel/mkm1999/chan180.reystress"),
            &[1, 2, 3, 4, 5],
        )
        .unwrap();
        let (h, ut) = (2.0, 2.0);
        let stress_rows = |fu: f64, fold: f64| -> Vec<[f64; 12]> {
            let mut out = Vec::new();
            for &yp in &[5.0, 30.0, 150.0] {
                let at = |c: usize| {
                    interp(&st.iter().map(|r| (r[0], r[c])).collect::<Vec<_>>(), yp).unwrap()
                };
                for upper in [false, true] {
                    let mut r = [0.0; 12];
                    r[0] = if upper { 1.5 } else { 0.5 };
                    r[1] = yp;
                    r[4] = fu * at(1) * ut * ut;
                    r[5] = at(2) * ut * ut;
                    r[6] = at(3) * ut * ut;
                    r[7] = if upper { fold } else { 1.0 } * at(4) * ut * ut;
                    out.push(r);
                }
            }
            out
        };
        let (each, all, n) = stress_error(&stress_rows(1.0, -1.0), &st, h, ut);
        assert_eq!(n, 6);
        assert!(
            each.iter().all(|e| *e < 1e-12) && all < 1e-12,
            "{each:?} {all}"
        );
        let (each, all, _) = stress_error(&stress_rows(2.0, -1.0), &st, h, ut);
        assert!((each[0] - 1.0).abs() < 1e-12 && each[1] < 1e-12);
        assert!(all > 0.3 && all < 1.0, "{all}");
        let (each, _, _) = stress_error(&stress_rows(1.0, 1.0), &st, h, ut);
        assert!((each[3] - 2f64.sqrt()).abs() < 1e-12, "{}", each[3]);
        let bad = Path::new("/nonexistent/profile.dat");
        assert!(read_profile(bad, [1, 2])
            .unwrap_err()
            .contains("cannot read"));
    }
}
