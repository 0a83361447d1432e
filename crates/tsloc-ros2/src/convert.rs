//! tsloc's poses in ROS's conventions.
//!
//! REP 103: SI units, right-handed frames; tsloc's station and site frames are E, N, H (x east,
//! y north, z up), i.e. ENU, as REP 103 asks of a map frame. REP 105: the station frame (or the
//! site frame it was set up in) is `map`, the robot base `base_link`.
//!
//! **Covariance.** tsloc orders a pose's 6 × 6 covariance rotation first, translation second,
//! as a left perturbation in the parent frame: `R' = exp([δθ]×) R`, `t' = t + δt`, with δθ and
//! δt both along the parent frame's axes. ROS's `PoseWithCovariance` is row-major over
//! (x, y, z, rotation about X, about Y, about Z) of the header frame, which is how
//! robot_localization reads it: the same perturbation with the blocks swapped,
//!
//! ```text
//! C_ros = P C_tsloc Pᵀ,   P = [ 0  I₃ ]
//!                             [ I₃ 0  ]
//! ```
//!
//! **Local origin.** Consumers that keep positions in float32 (RViz, some costmaps) lose
//! millimetres at national-grid magnitudes (float32 has 24 bits: 0.5 m steps at 6·10⁶ m);
//! every position is published less an `origin` (the covariance does not change).

use tsloc_solver::nalgebra::{Matrix6, UnitQuaternion, Vector3 as Vec3};
use tsloc_solver::{Pose as TslocPose, PoseWithCovariance as TslocPoseWithCovariance};

use crate::msg::{Point, Pose, PoseWithCovariance, Quaternion, Time, Transform, Vector3};

/// tsloc's covariance (rotation, translation) as ROS's row-major (translation, rotation).
pub fn ros_covariance(c: &Matrix6<f64>) -> [f64; 36] {
    // ROS index → tsloc index.
    let from = |i: usize| if i < 3 { i + 3 } else { i - 3 };
    let mut out = [0.0; 36];
    for (k, slot) in out.iter_mut().enumerate() {
        *slot = c[(from(k / 6), from(k % 6))];
    }
    out
}

/// A rotation as ROS's quaternion (x, y, z, w).
pub fn ros_quaternion(r: &tsloc_solver::nalgebra::Rotation3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(r);
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

/// A pose in the parent frame less `origin`.
pub fn ros_pose<F, T>(p: &TslocPose<F, T>, origin: &Vec3<f64>) -> Pose {
    let t = p.translation() - origin;
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: ros_quaternion(p.rotation()),
    }
}

/// A pose with its covariance, the position less `origin`.
pub fn ros_pose_with_covariance<F, T>(
    p: &TslocPoseWithCovariance<F, T>,
    origin: &Vec3<f64>,
) -> PoseWithCovariance {
    PoseWithCovariance {
        pose: ros_pose(&p.pose, origin),
        covariance: ros_covariance(&p.covariance),
    }
}

/// A pose as a TF transform of the child in the parent, less `origin`.
pub fn ros_transform<F, T>(p: &TslocPose<F, T>, origin: &Vec3<f64>) -> Transform {
    let pose = ros_pose(p, origin);
    Transform {
        translation: Vector3 {
            x: pose.position.x,
            y: pose.position.y,
            z: pose.position.z,
        },
        rotation: pose.orientation,
    }
}

/// The host's time since the Unix epoch (what a stamp is counted from).
pub fn now() -> std::time::Duration {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default()
}

/// A time since the Unix epoch as `builtin_interfaces/Time` (seconds saturate at i32's range).
pub fn ros_time(since_epoch: std::time::Duration) -> Time {
    Time {
        sec: i32::try_from(since_epoch.as_secs()).unwrap_or(i32::MAX),
        nanosec: since_epoch.subsec_nanos(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tsloc_solver::nalgebra::Rotation3;
    use tsloc_solver::{Base, Station};

    #[test]
    fn the_covariance_swaps_its_blocks_into_ros_order() {
        // Every entry distinct: C[(r, c)] = 10 r + c (tsloc indices: 0–2 rotation, 3–5 translation).
        let c = Matrix6::from_fn(|r, c| (10 * r + c) as f64);
        let ros = ros_covariance(&c);
        // ROS (0, 0) is x–x: tsloc (3, 3); ROS (0, 3) is x–rotX: tsloc (3, 0); ROS (5, 2) is
        // rotZ–z: tsloc (2, 5).
        assert_eq!(ros[0], 33.0);
        assert_eq!(ros[3], 30.0);
        assert_eq!(ros[5 * 6 + 2], 25.0);
        assert_eq!(ros[3 * 6 + 3], 0.0);
        // A permutation: the same multiset of entries, symmetric stays symmetric.
        let mut a: Vec<f64> = c.iter().copied().collect();
        let mut b = ros.to_vec();
        a.sort_by(f64::total_cmp);
        b.sort_by(f64::total_cmp);
        assert_eq!(a, b);
    }

    #[test]
    fn a_perturbation_of_the_pose_is_the_same_in_both_orders() {
        // A rotation about the parent's z and a shift along its x, as tsloc orders them, read
        // back from ROS's order: the variances land on rotZ and x.
        let mut c = Matrix6::zeros();
        c[(2, 2)] = 4e-6; // yaw, rad²
        c[(3, 3)] = 9e-6; // x, m²
        c[(2, 3)] = 1e-6;
        c[(3, 2)] = 1e-6;
        let ros = ros_covariance(&c);
        assert_eq!(ros[5 * 6 + 5], 4e-6);
        assert_eq!(ros[0], 9e-6);
        assert_eq!(ros[5], 1e-6);
        assert_eq!(ros[5 * 6], 1e-6);
    }

    #[test]
    fn poses_keep_their_rotation_and_lose_the_origin() {
        let r = Rotation3::from_euler_angles(0.1, -0.2, 2.9);
        let p = TslocPose::<Base, Station>::new(r, Vec3::new(5_500_000.25, 210_000.5, 410.0));
        let origin = Vec3::new(5_500_000.0, 210_000.0, 400.0);
        let ros = ros_pose(&p, &origin);
        assert_eq!(
            (ros.position.x, ros.position.y, ros.position.z),
            (0.25, 0.5, 10.0)
        );
        let q = ros.orientation;
        let back = UnitQuaternion::from_quaternion(tsloc_solver::nalgebra::Quaternion::new(
            q.w, q.x, q.y, q.z,
        ));
        assert!(back.to_rotation_matrix().angle_to(&r) < 1e-12);
        assert_eq!(ros_time(std::time::Duration::new(12, 345)).nanosec, 345);
    }
}
