//! Frame markers. A [`crate::Pose`] names the frame it maps from and the frame it maps to.

/// The robot base frame B (on the floor, z up, x forward).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Base {}

/// The total-station frame S (levelled, z up, Hz measured clockwise from +y).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Station {}

/// The site frame W (construction-site coordinates, z up).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Site {}
