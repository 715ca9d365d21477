//! The property every mesh reader must keep, shared by the fuzz targets and by the stable replay
//! test `crates/multifrac/tests/io_fuzz_smoke.rs` (which includes this file by `#[path]`):
//! a rejection is an error whose message starts with `fuzz.<ext>:` (the file, then the line where
//! known); an accepted mesh is valid with no warnings left (clockwise triangles were reoriented),
//! has finite coordinates and finite positive triangle areas, and round-trips exactly through its
//! own format and through `.msh`. A panic is a finding by itself.
use multifrac::io::{parse_inp, parse_msh, parse_vtu, write_inp, write_msh, write_vtu, MeshFile};
use multifrac::mesh::{Cell, Mesh, MeshError};
use multifrac::voigt::Plane;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Format {
    Inp,
    Msh,
    Vtu,
}

/// What a reader did with an input that kept the property.
#[derive(Debug, PartialEq)]
pub enum Outcome {
    Accepted,
    Rejected,
}

impl Format {
    pub fn ext(self) -> &'static str {
        match self {
            Format::Inp => "inp",
            Format::Msh => "msh",
            Format::Vtu => "vtu",
        }
    }

    fn parse(self, text: &str, name: &str) -> Result<MeshFile, MeshError> {
        match self {
            Format::Inp => parse_inp(text, name),
            Format::Msh => parse_msh(text, name),
            Format::Vtu => parse_vtu(text, name),
        }
    }

    /// Writes `mf` in this format and reads it back.
    fn round_trip(self, mf: &MeshFile) -> Result<MeshFile, String> {
        let name = format!("back.{}", self.ext());
        let mut buf = Vec::new();
        match self {
            Format::Inp => write_inp(&mf.mesh, mf.plane.unwrap_or(Plane::Strain), &mut buf).map_err(|e| format!("write: {e}"))?,
            Format::Msh => write_msh(&mf.mesh, &mut buf).map_err(|e| format!("write: {e}"))?,
            Format::Vtu => {
                // The VTU writer takes a path; one file per process and thread.
                let tag = format!("{:?}", std::thread::current().id()).replace(|c: char| !c.is_ascii_alphanumeric(), "");
                let path = std::env::temp_dir().join(format!("multifrac-fuzz-{}-{tag}.vtu", std::process::id()));
                let all: Vec<usize> = (0..mf.mesh.num_cells()).collect();
                write_vtu(&path, &mf.mesh, &all, &[], &[]).map_err(|e| format!("write: {e}"))?;
                buf = std::fs::read(&path).map_err(|e| format!("read back: {e}"))?;
            }
        }
        self.parse(&String::from_utf8_lossy(&buf), &name).map_err(|e| format!("read back: {e}"))
    }
}

/// Reads `input` as file `fuzz.<ext>`; `Err` says which property broke.
pub fn check(format: Format, input: &[u8]) -> Result<Outcome, String> {
    let name = format!("fuzz.{}", format.ext());
    let text = String::from_utf8_lossy(input);
    let mf = match format.parse(&text, &name) {
        Ok(mf) => mf,
        Err(e) => {
            let message = e.to_string();
            return if message.starts_with(&format!("{name}:")) { Ok(Outcome::Rejected) } else { Err(format!("unlocated error: {message}")) };
        }
    };
    invariants(&mf.mesh)?;
    for (what, f) in [("own format", format), ("msh", Format::Msh)] {
        let back = f.round_trip(&mf).map_err(|e| format!("{what} round trip fails: {e}"))?;
        if back.mesh != mf.mesh {
            return Err(format!("{what} round trip differs: the mesh read back is not the mesh written"));
        }
    }
    Ok(Outcome::Accepted)
}

/// Properties every accepted mesh has.
fn invariants(m: &Mesh) -> Result<(), String> {
    match m.validate() {
        Ok(w) if w.is_empty() => {}
        Ok(w) => return Err(format!("warnings after reading: {w:?}")),
        Err(e) => return Err(format!("accepted an invalid mesh: {e}")),
    }
    if let Some(p) = m.nodes.iter().find(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(format!("non-finite coordinate {p:?}"));
    }
    for (i, c) in m.cells.iter().enumerate() {
        if let Cell::Tri3([a, b, c]) = *c {
            let (pa, pb, pc) = (m.nodes[a], m.nodes[b], m.nodes[c]);
            let twice_area = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (pb[1] - pa[1]);
            if !(twice_area.is_finite() && twice_area > 0.0) {
                return Err(format!("triangle area not finite and positive: element {}: 2·area = {twice_area}", m.cell_labels[i]));
            }
        }
    }
    Ok(())
}
