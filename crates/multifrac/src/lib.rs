//! multifrac: two-way coupled multiscale (FE²) fracture simulation of 2D heterogeneous
//! quasi-brittle materials.
//!
//! Modules are listed in import order: a module may only use modules above it.
pub mod assembly;
pub mod bifurcation;
pub mod checkpoint;
pub mod dof;
pub mod element;
pub mod homogenize;
pub mod io;
pub mod material;
pub mod mesh;
pub mod model;
pub mod multiscale;
pub mod periodic;
pub mod seams;
pub mod simulation;
pub mod solver;
pub mod state;
pub mod supports;
pub mod tiling;
pub mod voigt;
