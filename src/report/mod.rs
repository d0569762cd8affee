//! Figures for people: the paper's figures from evaluation traces and training metrics, drawn
//! with no plotting dependency.
//!
//! - [`animate`]: an episode as an animated GIF.
//! - [`figures`]: trajectories, formation errors, states and controls, training curves.
//! - [`plot`]: SVG and PNG line plots (a small raster and an embedded font).

pub mod animate;
pub mod figures;
pub mod plot;
