//! multifrac: two-way coupled multiscale (FE²) fracture simulation of 2D heterogeneous
//! quasi-brittle materials.
//!
//! Modules are listed in import order: a module may only use modules above it.
pub mod voigt;
pub mod mesh;
pub mod material;
pub mod element;
pub mod state;
pub mod dof;
pub mod assembly;
pub mod solver;
pub mod model;
pub mod io;
pub mod periodic;
pub mod seams;
pub mod homogenize;
pub mod bifurcation;
pub mod multiscale;
pub mod codec;
pub mod checkpoint;
pub mod simulation;
