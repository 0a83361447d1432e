//! Axis-aligned boxes, segment tests, and the robot's reach workspace.

use nalgebra::Vector3;

/// An axis-aligned box in the robot base frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Aabb {
    /// The corner with the smallest coordinates.
    pub min: Vector3<f64>,
    /// The corner with the largest coordinates.
    pub max: Vector3<f64>,
}

impl Aabb {
    /// A box from two corners.
    pub const fn new(min: Vector3<f64>, max: Vector3<f64>) -> Self {
        Self { min, max }
    }

    /// The box of half extents `half` centred at `centre`.
    pub fn around(centre: &Vector3<f64>, half: &Vector3<f64>) -> Self {
        Self {
            min: centre - half,
            max: centre + half,
        }
    }

    /// Whether the two boxes share any volume or surface.
    pub fn overlaps(&self, other: &Aabb) -> bool {
        (0..3).all(|k| self.min[k] <= other.max[k] && other.min[k] <= self.max[k])
    }

    /// Whether the segment from `a` to `b` touches the box (slab method).
    pub fn intersects_segment(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        let d = b - a;
        let (mut t_min, mut t_max) = (0.0f64, 1.0f64);
        for k in 0..3 {
            if libm::fabs(d[k]) < 1e-15 {
                if a[k] < self.min[k] || a[k] > self.max[k] {
                    return false;
                }
            } else {
                let (t1, t2) = ((self.min[k] - a[k]) / d[k], (self.max[k] - a[k]) / d[k]);
                let (lo, hi) = if t1 <= t2 { (t1, t2) } else { (t2, t1) };
                t_min = t_min.max(lo);
                t_max = t_max.min(hi);
                if t_min > t_max {
                    return false;
                }
            }
        }
        true
    }

    /// Whether every coordinate is finite and `min ≤ max` on every axis.
    pub fn is_valid(&self) -> bool {
        self.min
            .iter()
            .chain(self.max.iter())
            .all(|x| x.is_finite())
            && (0..3).all(|k| self.min[k] <= self.max[k])
    }
}

/// The arm's reach: a sphere of radius `r` about (0, 0, h), in front of the robot (x > 0) and
/// above the floor (z > z_min).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Workspace {
    /// Height of the arm base above the floor, metres.
    pub h: f64,
    /// Reach radius, metres.
    pub r: f64,
    /// Lowest allowed height, metres.
    pub z_min: f64,
}

impl Default for Workspace {
    /// The paper's In-Situ Fabricator: h = 1.0 m, r = 2.55 m, z_min = 0.05 m.
    fn default() -> Self {
        Self {
            h: 1.0,
            r: 2.55,
            z_min: 0.05,
        }
    }
}

impl Workspace {
    /// The arm base, the centre of the reach sphere.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.h)
    }

    /// The nearest point to `p` that is inside the reach sphere, in front of the robot and above
    /// `z_min`, each by a margin of 1 mm (a few alternating projections).
    pub fn project(&self, p: &Vector3<f64>) -> Vector3<f64> {
        const MARGIN: f64 = 1e-3;
        let c = self.centre();
        let mut q = *p;
        for _ in 0..4 {
            q.x = q.x.max(MARGIN);
            q.z = q.z.max(self.z_min + MARGIN);
            let d = q - c;
            let n = d.norm();
            let limit = self.r - MARGIN;
            if n > limit && n > 0.0 {
                q = c + d * (limit / n);
            }
        }
        q
    }
}
