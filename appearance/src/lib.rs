//! Art-directed appearance.
//!
//! An appearance constraint is an RGB (its colour under the model's white) plus the colours it
//! must take under other lights. [`smoothest`] finds its spectrum: the smoothest reflectance in
//! [0, 1] meeting all of them, a convex quadratic program solved by Clarabel. A target no such
//! reflectance reaches is refused with the nearest reachable colour, or replaced by it
//! ([`Fallback`]).
//!
//! How far a colour can move under another light is its metamer mismatch region: [`Region`]
//! samples its boundary with one linear program per direction, each point with the reflectance
//! that reaches it, solved exactly by a simplex made for their shape.
//!
//! - `target`: the constraint, its targets, the fallback and the errors;
//! - `smooth`: the smoothest reflectance; `nearest`: the nearest reachable colours;
//! - `region`: the mismatch region; `directions`: directions on the sphere;
//! - `program`: the one convex program (Clarabel) the rest is built on; `rows`: its pieces;
//! - `simplex`: the region's linear programs, solved exactly (Clarabel as the fallback).

mod directions;
mod nearest;
mod program;
mod region;
mod rows;
mod simplex;
mod smooth;
mod target;

pub use region::{
    BoundaryPoint, Extent, Placement, Region, SupportSolver, DEFAULT_DIRECTIONS, MAX_DIRECTIONS,
    MIN_DIRECTIONS,
};
pub use smooth::{smoothest, smoothest_nonnegative, Reached, Solved};
pub use target::{check_lab, AppearanceConstraint, AppearanceError, Fallback, Target, Unreachable};
