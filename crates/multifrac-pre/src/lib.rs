//! multifrac preprocessor (the dissertation's MIDAS-VT-Pre, appendix A): microstructure image
//! or generator → conforming triangle mesh → cohesive interface insertion → renumbering.
//!
//! Modules in pipeline order; the output type is [`multifrac::mesh::Mesh`].
//!
//! - [`generate`]: random circles/ellipses at a target fraction with a gap (force-biased
//!   packing, reaches 0.55 for monodisperse circles), single-particle cells.
//! - [`segment`]: Case I image → particle polygons (background correction, Otsu / adaptive /
//!   fixed threshold, hole filling, watershed split, marching squares, convexing, flags);
//!   [`imaging`] holds its pixel operations.
//! - [`mesher`]: conforming constrained-Delaunay triangles, `Phase1`/`Phase2`, graded;
//!   optionally with matching nodes on opposite edges (periodic BCs, `periodic_border`).
//! - [`cohesive`]: Algorithm 1 — node duplication and `Cohesive4` on every zone edge.
//! - [`sets`], [`renumber`]: boundary node sets, Reverse Cuthill–McKee.
//! - [`templates`]: tension, shear, 3- and 4-point bending specimens for the global scale.
//! - [`band`]: a specimen whose mid-span band holds the tiled microstructure (DNS of FE²).
//! - [`figure`]: PNGs of microstructures, found boundaries and meshes.
//! - [`pipeline`]: [`pipeline::PrepConfig`] → [`pipeline::run`] → export.
pub mod band;
pub mod cohesive;
pub mod error;
pub mod figure;
pub mod generate;
pub mod geometry;
pub mod imaging;
pub mod mesher;
mod periodic_border;
pub mod pipeline;
pub mod renumber;
pub mod segment;
pub mod sets;
pub mod templates;

pub use error::PreError;
