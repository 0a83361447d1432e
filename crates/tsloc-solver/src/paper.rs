//! The paper's baselines (Ercan et al., ISARC 2019): the three-point construction (Eq. 1–6)
//! and the arbitrary-point optimisation under Eq. 8's constraints with the squared deviations
//! the authors' published code minimises, from their four initial guesses. Eq. 7's sum of
//! norms is in [`crate::sum_of_norms`].

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

use crate::error::SolveError;
use crate::observation::{Prepared, all_active, centroids};
use crate::so3::{nearest_rotation, skew};

/// Largest angle (radians) between P1 − P2 and the robot's x axis, or P3 − P2 and its y axis,
/// still accepted as the paper's L layout.
const L_LAYOUT_ANGLE: f64 = 1e-3;
/// Shortest accepted L-layout leg, metres.
const L_LAYOUT_MIN_LEG: f64 = 0.05;

/// The paper's Eq. 4 frame: columns X̄, Ȳ, Z̄ and the origin O_w, all in the station frame.
/// With noisy data X̄ and Ȳ are not orthogonal, so `axes` is not a rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PaperFrame {
    pub(crate) axes: Matrix3<f64>,
    pub(crate) origin: Vector3<f64>,
}

fn unit(v: Vector3<f64>) -> Result<Vector3<f64>, SolveError> {
    let n = v.norm();
    if n > 0.0 && n.is_finite() {
        Ok(v / n)
    } else {
        Err(SolveError::SingularSystem)
    }
}

/// Checks the L layout: P1 = P2 + d₁·x̂, P3 = P2 + d₂·ŷ in the robot frame (P2 the corner).
fn check_l_layout(set: &[Prepared]) -> Result<(), SolveError> {
    if set.len() != 3 {
        return Err(if set.len() < 3 {
            SolveError::TooFewPoints {
                count: set.len(),
                required: 3,
            }
        } else {
            SolveError::TooManyPoints {
                count: set.len(),
                capacity: 3,
            }
        });
    }
    let corner = set[1].robot;
    for (index, axis) in [(0usize, Vector3::x()), (2usize, Vector3::y())] {
        let leg = set[index].robot - corner;
        let len = leg.norm();
        if !(len >= L_LAYOUT_MIN_LEG) || leg.dot(&axis) < len * libm::cos(L_LAYOUT_ANGLE) {
            return Err(SolveError::NotLLayout { point: index });
        }
    }
    Ok(())
}

/// Eq. 1–3 exactly: X = M₁ − M₂, Y = M₃ − M₂, Z = X × Y, normalised; O_w = M₂ − P₂ˣX̄ − P₂ʸȲ − P₂ᶻZ̄.
pub(crate) fn three_point_literal(set: &[Prepared]) -> Result<PaperFrame, SolveError> {
    check_l_layout(set)?;
    let (m1, m2, m3) = (set[0].station, set[1].station, set[2].station);
    let x = unit(m1 - m2)?;
    let y = unit(m3 - m2)?;
    let z = unit((m1 - m2).cross(&(m3 - m2)))?;
    let p2 = set[1].robot;
    let origin = m2 - x * p2.x - y * p2.y - z * p2.z;
    Ok(PaperFrame {
        axes: Matrix3::from_columns(&[x, y, z]),
        origin,
    })
}

/// Eq. 1–3 with Gram–Schmidt re-orthogonalisation: Ȳ ← Z̄ × X̄ after Eq. 2.
pub(crate) fn three_point_gram_schmidt(
    set: &[Prepared],
) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
    let literal = three_point_literal(set)?;
    let x = literal.axes.column(0).into_owned();
    let z = literal.axes.column(2).into_owned();
    let y = z.cross(&x);
    let p2 = set[1].robot;
    let origin = set[1].station - x * p2.x - y * p2.y - z * p2.z;
    let r = Matrix3::from_columns(&[x, y, z]);
    Ok((Rotation3::from_matrix_unchecked(r), origin))
}

impl PaperFrame {
    /// The nearest proper rotation to the Eq. 4 axes, for covariance and comparisons.
    pub(crate) fn nearest_pose(&self) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
        Ok((
            nearest_rotation(&self.axes).ok_or(SolveError::SingularSystem)?,
            self.origin,
        ))
    }
}

type State = SVector<f64, 9>;
type Kkt = SMatrix<f64, 12, 12>;

const MAX_ITER: u32 = 100;
/// Relative step size at which the iterations stop.
const STEP_TOL: f64 = 1e-13;

fn axes_of(x: &State) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(x[0], x[1], x[2]),
        Vector3::new(x[3], x[4], x[5]),
        Vector3::new(x[6], x[7], x[8]),
    )
}

/// Restores the constraints of Eq. 8 (|X| = |Y| = 1, X·Y = 0) by Gram–Schmidt.
fn restore(x: &mut State) -> Result<(), SolveError> {
    let (_, ax, ay) = axes_of(x);
    let ax = unit(ax)?;
    let ay = unit(ay - ax * ax.dot(&ay))?;
    x.fixed_rows_mut::<3>(3).copy_from(&ax);
    x.fixed_rows_mut::<3>(6).copy_from(&ay);
    Ok(())
}

fn residual(x: &State, p: &Vector3<f64>, m: &Vector3<f64>) -> Vector3<f64> {
    let (o, ax, ay) = axes_of(x);
    o + ax * p.x + ay * p.y + ax.cross(&ay) * p.z - m
}

fn cost(set: &[Prepared], p_bar: &Vector3<f64>, m_bar: &Vector3<f64>, x: &State) -> f64 {
    set.iter()
        .map(|pt| residual(x, &(pt.robot - p_bar), &(pt.station - m_bar)).norm_squared())
        .sum()
}

/// One run of the equality-constrained Gauss–Newton (SQP) iteration from `x`.
fn run(
    set: &[Prepared],
    p_bar: &Vector3<f64>,
    m_bar: &Vector3<f64>,
    mut x: State,
) -> Result<(State, u32), SolveError> {
    restore(&mut x)?;
    for iteration in 1..=MAX_ITER {
        let (_, ax, ay) = axes_of(&x);
        let mut normal = SMatrix::<f64, 9, 9>::zeros();
        let mut gradient = State::zeros();
        for pt in set {
            let p = pt.robot - p_bar;
            let r = residual(&x, &p, &(pt.station - m_bar));
            let mut j = SMatrix::<f64, 3, 9>::zeros();
            j.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            j.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(Matrix3::identity() * p.x - skew(&ay) * p.z));
            j.fixed_view_mut::<3, 3>(0, 6)
                .copy_from(&(Matrix3::identity() * p.y + skew(&ax) * p.z));
            normal += j.transpose() * j;
            gradient += j.transpose() * r;
        }
        // Constraint Jacobian of (X·Y, |X|² − 1, |Y|² − 1).
        let mut kkt = Kkt::zeros();
        kkt.fixed_view_mut::<9, 9>(0, 0).copy_from(&normal);
        let mut a = SMatrix::<f64, 3, 9>::zeros();
        a.fixed_view_mut::<1, 3>(0, 3).copy_from(&ay.transpose());
        a.fixed_view_mut::<1, 3>(0, 6).copy_from(&ax.transpose());
        a.fixed_view_mut::<1, 3>(1, 3)
            .copy_from(&(ax.transpose() * 2.0));
        a.fixed_view_mut::<1, 3>(2, 6)
            .copy_from(&(ay.transpose() * 2.0));
        kkt.fixed_view_mut::<3, 9>(9, 0).copy_from(&a);
        kkt.fixed_view_mut::<9, 3>(0, 9).copy_from(&a.transpose());
        let mut rhs = SVector::<f64, 12>::zeros();
        rhs.fixed_rows_mut::<9>(0).copy_from(&(-gradient));
        rhs[9] = -ax.dot(&ay);
        rhs[10] = -(ax.norm_squared() - 1.0);
        rhs[11] = -(ay.norm_squared() - 1.0);
        let step = kkt.lu().solve(&rhs).ok_or(SolveError::SingularSystem)?;
        let dx = step.fixed_rows::<9>(0).into_owned();
        if !dx.iter().all(|v| v.is_finite()) {
            return Err(SolveError::SingularSystem);
        }
        x += dx;
        restore(&mut x)?;
        if dx.amax() < STEP_TOL * (1.0 + x.fixed_rows::<3>(0).amax()) {
            return Ok((x, iteration));
        }
    }
    Err(SolveError::NotConverged {
        iterations: MAX_ITER,
    })
}

fn to_pose(
    x: &State,
    p_bar: &Vector3<f64>,
    m_bar: &Vector3<f64>,
) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
    let (o, ax, ay) = axes_of(x);
    let m = Matrix3::from_columns(&[ax, ay, ax.cross(&ay)]);
    let rotation = nearest_rotation(&m).ok_or(SolveError::SingularSystem)?;
    // Centred model: m − m̄ = O + R (p − p̄)  ⇒  t = m̄ + O − R p̄.
    Ok((rotation, m_bar + o - rotation * p_bar))
}

/// Eq. 8 from the authors' four initial guesses (O = 0, axes turned about z by 0°, 90°, 180°,
/// 270°), keeping the lowest cost. Returns the pose and the total iterations.
pub(crate) fn arbitrary_points(
    set: &[Prepared],
) -> Result<(Rotation3<f64>, Vector3<f64>, u32), SolveError> {
    let (p_bar, m_bar, _) = centroids(set, all_active(set.len()));
    let mut best: Option<(f64, State)> = None;
    let mut total_iterations = 0;
    let mut last_error = SolveError::NotConverged { iterations: 0 };
    for quarter in 0..4 {
        let angle = quarter as f64 * core::f64::consts::FRAC_PI_2;
        let (s, c) = (libm::sin(angle), libm::cos(angle));
        let start = State::from_column_slice(&[0.0, 0.0, 0.0, c, s, 0.0, -s, c, 0.0]);
        match run(set, &p_bar, &m_bar, start) {
            Ok((x, iterations)) => {
                total_iterations += iterations;
                let value = cost(set, &p_bar, &m_bar, &x);
                if best.is_none_or(|(b, _)| value < b) {
                    best = Some((value, x));
                }
            }
            Err(e) => last_error = e,
        }
    }
    let (_, x) = best.ok_or(last_error)?;
    let (r, t) = to_pose(&x, &p_bar, &m_bar)?;
    Ok((r, t, total_iterations))
}

/// Eq. 8 from a single start near the solution (used for the linearised covariance).
pub(crate) fn arbitrary_points_from(
    set: &[Prepared],
    rotation: &Rotation3<f64>,
    translation: &Vector3<f64>,
) -> Result<(Rotation3<f64>, Vector3<f64>), SolveError> {
    let (p_bar, m_bar, _) = centroids(set, all_active(set.len()));
    let r = rotation.matrix();
    let o = rotation * p_bar + translation - m_bar;
    let mut start = State::zeros();
    start.fixed_rows_mut::<3>(0).copy_from(&o);
    start.fixed_rows_mut::<3>(3).copy_from(&r.column(0));
    start.fixed_rows_mut::<3>(6).copy_from(&r.column(1));
    let (x, _) = run(set, &p_bar, &m_bar, start)?;
    to_pose(&x, &p_bar, &m_bar)
}
