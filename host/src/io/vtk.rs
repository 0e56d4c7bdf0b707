//! VTK snapshots (`.vtu` + `.pvd`), written atomically.

use super::write_atomic;
use crate::sim::Sim;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tsph_sdk::{Dim, FieldKind, Vector};

/// VTK snapshots and their `.pvd` time series.
pub struct Snapshots {
    dir: PathBuf,
    entries: Vec<(f64, String)>,
    provenance: String,
}

fn data_array(out: &mut String, name: &str, ncomp: usize, values: impl Iterator<Item = f64>) {
    let _ = writeln!(out, "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{ncomp}\" format=\"ascii\">");
    let mut line = String::new();
    for (k, v) in values.enumerate() {
        let _ = write!(line, "{v:e} ");
        if k % 12 == 11 {
            out.push_str(line.trim_end());
            out.push('\n');
            line.clear();
        }
    }
    if !line.is_empty() {
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out.push_str("        </DataArray>\n");
}

impl Snapshots {
    /// Snapshots go to `dir`; `provenance` is written into each file as an XML comment.
    pub fn new(dir: &Path, provenance: String) -> Snapshots {
        Snapshots {
            dir: dir.to_path_buf(),
            entries: Vec::new(),
            provenance: provenance.replace("--", "- -"),
        }
    }

    /// Writes `snapshot_<k>.vtu` with every particle field, the closure's included, and adds it
    /// to `snapshots.pvd`.
    pub fn write<D: Dim>(&mut self, sim: &Sim<D>) -> Result<(), String> {
        let name = format!("snapshot_{:05}.vtu", self.entries.len());
        let all: Vec<usize> = (0..sim.n()).collect();
        self.write_subset(sim, &all, &name)?;
        self.entries.push((sim.t, name));
        let mut pvd = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n");
        for (t, f) in &self.entries {
            let _ = writeln!(
                pvd,
                "    <DataSet timestep=\"{t:e}\" part=\"0\" file=\"{f}\"/>"
            );
        }
        pvd.push_str("  </Collection>\n</VTKFile>\n");
        write_atomic(&self.dir.join("snapshots.pvd"), pvd.as_bytes())
    }

    /// Writes the particles `idx` with all their fields to `name` (a snapshot, or the offending
    /// particles of a blow-up and their neighbours). Written to a temporary name and renamed.
    pub fn write_subset<D: Dim>(
        &self,
        sim: &Sim<D>,
        idx: &[usize],
        name: &str,
    ) -> Result<(), String> {
        let n = idx.len();
        let dim = D::D;
        let mut s = String::with_capacity(n * 200);
        s.push_str("<?xml version=\"1.0\"?>\n");
        let _ = writeln!(
            s,
            "<!-- {} t = {:e}, step {} -->",
            self.provenance, sim.t, sim.step
        );
        s.push_str("<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <UnstructuredGrid>\n");
        let _ = writeln!(s, "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"0\">");
        s.push_str("      <Points>\n");
        // Positions are wrapped only at list rebuilds; show them inside the box.
        let v3 = |v: D::V| (0..3).map(move |d| if d < dim { v.get(d) } else { 0.0 });
        data_array(
            &mut s,
            "position",
            3,
            idx.iter().flat_map(|&i| v3(sim.grid.wrap(sim.pos[i]))),
        );
        s.push_str("      </Points>\n      <PointData>\n");
        data_array(
            &mut s,
            "velocity",
            3,
            idx.iter().flat_map(|&i| v3(sim.vel[i])),
        );
        data_array(
            &mut s,
            "acceleration",
            3,
            idx.iter().flat_map(|&i| v3(sim.acc[i])),
        );
        data_array(&mut s, "density", 1, idx.iter().map(|&i| sim.rho[i]));
        data_array(&mut s, "pressure", 1, idx.iter().map(|&i| sim.p[i]));
        data_array(&mut s, "mass", 1, idx.iter().map(|&i| sim.mass[i]));
        if !sim.kind.is_empty() {
            data_array(&mut s, "wall", 1, idx.iter().map(|&i| sim.kind[i] as f64));
        }
        data_array(&mut s, "id", 1, idx.iter().map(|&i| sim.id[i] as f64));
        if !sim.nu_t.is_empty() {
            data_array(&mut s, "nu_t", 1, idx.iter().map(|&i| sim.nu_t[i]));
        }
        if let Some(c) = &sim.closure {
            for (k, f) in c.spec.fields.iter().enumerate() {
                let nc = f.kind.components(dim);
                let vals = &sim.fields[k];
                match f.kind {
                    FieldKind::Vector => data_array(
                        &mut s,
                        &f.name,
                        3,
                        idx.iter().flat_map(|&i| {
                            (0..3).map(move |d| if d < dim { vals[i * nc + d] } else { 0.0 })
                        }),
                    ),
                    _ => data_array(
                        &mut s,
                        &f.name,
                        nc,
                        idx.iter()
                            .flat_map(|&i| vals[i * nc..(i + 1) * nc].iter().copied()),
                    ),
                }
            }
        }
        s.push_str("      </PointData>\n      <Cells>\n");
        s.push_str("        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\"></DataArray>\n");
        s.push_str(
            "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\"></DataArray>\n",
        );
        s.push_str(
            "        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\"></DataArray>\n",
        );
        s.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
        write_atomic(&self.dir.join(name), s.as_bytes())
    }
}
