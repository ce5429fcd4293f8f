//! Rigid poses and the one place that decides camera axis conventions.
//!
//! Every pose inside zing3d is a `world_from_camera` rigid transform ([`Pose`]): it maps a point in
//! OpenCV camera axes (x right, y down, z forward, metres) to the world frame,
//! `point_in_world = world_from_camera * point_in_camera`. Datasets that use other camera axes are
//! converted at the reader with [`world_from_camera_cv`]; nothing downstream computes in another
//! convention.
//!
//! The world's up direction is a property of the dataset, not of this crate: see [`WorldUp`].

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Quaternion, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};
use serde::{Deserialize, Serialize};

use crate::error::{GeometryError, Result};

/// A rigid `world_from_camera` (or `a_from_b`) transform, metres.
pub type Pose = Isometry3<f64>;

/// How far `R^T R` may stray from the identity before a matrix is rejected as not a rotation.
/// Real trajectories (3DMatch, SUN3D) are stored with a few 1e-3 of drift; they are re-orthonormalised.
pub const ROTATION_ORTHONORMALITY_TOLERANCE: f64 = 2e-2;

/// Largest camera translation accepted, metres: `|t| <= 1e5` (100 km), beyond any building, campus
/// or city-block map. A larger translation is a corrupt pose (a finite but absurd value, `1e308`,
/// would otherwise found rooms of that extent and overflow the map).
pub const MAX_TRANSLATION_M: f64 = 1e5;

/// Rejects a translation longer than [`MAX_TRANSLATION_M`].
fn check_translation(t: &Vector3<f64>) -> Result<()> {
    let norm = t.norm();
    if !norm.is_finite() || norm > MAX_TRANSLATION_M {
        return Err(GeometryError::InvalidPose(format!(
            "translation [{} {} {}] is {norm:e} m from the origin, more than the {MAX_TRANSLATION_M:e} m accepted",
            t.x, t.y, t.z
        )));
    }
    Ok(())
}

/// Camera axis conventions found in datasets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CameraConvention {
    /// x right, y down, z forward: OpenCV, the internal convention.
    #[default]
    #[serde(alias = "opencv", alias = "cv")]
    OpenCv,
    /// x right, y up, z backward (the camera looks along -z): OpenGL, Habitat-sim, Blender, NeRF.
    #[serde(alias = "opengl", alias = "gl", alias = "habitat")]
    OpenGl,
    /// X right, Y forward, Z down: the ZING-3D paper's back-projection `X = (u-cx)/fx d, Y = d,
    /// Z = (v-cy)/fy d`. It is a mirrored (left-handed) frame.
    #[serde(alias = "paper")]
    XRightYForwardZDown,
}

impl CameraConvention {
    /// The linear map taking coordinates in this convention's camera frame to OpenCV camera axes:
    /// `point_in_cv = cv_from_this * point_in_this`.
    pub fn cv_from_this(self) -> Matrix3<f64> {
        match self {
            Self::OpenCv => Matrix3::identity(),
            Self::OpenGl => Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
            // cv.x = X, cv.y (down) = Z, cv.z (forward) = Y
            Self::XRightYForwardZDown => Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0),
        }
    }

    /// Whether the convention is a right-handed frame.
    pub fn is_right_handed(self) -> bool {
        self.cv_from_this().determinant() > 0.0
    }

    /// Converts a point from this convention's camera frame into OpenCV camera axes.
    pub fn point_to_cv(self, point_in_this: &Vector3<f64>) -> Vector3<f64> {
        self.cv_from_this() * point_in_this
    }
}

/// Converts a `world_from_camera` 4x4 matrix whose camera axes follow `convention` into an OpenCV-axes
/// [`Pose`]: `world_from_camera_cv = world_from_camera_this * this_from_cv`.
///
/// For a mirrored convention the input's rotation block must itself be improper (det = -1), as it is when
/// a left-handed camera frame is mapped into a right-handed world; anything else is rejected.
///
/// ```
/// use nalgebra::Matrix4;
/// use zing3d_geometry::{world_from_camera_cv, CameraConvention};
/// // An OpenGL camera at the origin looking along world -z ...
/// let gl = Matrix4::identity();
/// let cv = world_from_camera_cv(&gl, CameraConvention::OpenGl).unwrap();
/// // ... has its OpenCV optical axis (camera +z) pointing along world -z.
/// let forward = cv.rotation * nalgebra::Vector3::z();
/// assert!((forward.z + 1.0).abs() < 1e-12);
/// ```
pub fn world_from_camera_cv(world_from_camera: &Matrix4<f64>, convention: CameraConvention) -> Result<Pose> {
    let this_from_cv = convention.cv_from_this().transpose(); // the axis maps are orthogonal
    let mut m = *world_from_camera;
    let r = m.fixed_view::<3, 3>(0, 0) * this_from_cv;
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    pose_from_matrix(&m)
}

/// A rigid pose from a 4x4 homogeneous matrix.
///
/// Rejects non-finite entries, a translation longer than [`MAX_TRANSLATION_M`], a last row other than
/// `[0 0 0 1]`, and rotation blocks that are not (within [`ROTATION_ORTHONORMALITY_TOLERANCE`]) proper
/// rotations. Slightly drifted rotations are projected onto the nearest rotation.
pub fn pose_from_matrix(m: &Matrix4<f64>) -> Result<Pose> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(GeometryError::InvalidPose("matrix has non-finite entries".into()));
    }
    check_translation(&Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]))?;
    let last = m.row(3);
    if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-6 {
        return Err(GeometryError::InvalidPose(format!(
            "last row is [{} {} {} {}], expected [0 0 0 1]",
            last[0], last[1], last[2], last[3]
        )));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let drift = (r.transpose() * r - Matrix3::identity()).abs().max();
    if drift > ROTATION_ORTHONORMALITY_TOLERANCE {
        return Err(GeometryError::InvalidPose(format!(
            "rotation block is not orthonormal (max |R^T R - I| = {drift:.3e})"
        )));
    }
    if r.determinant() <= 0.0 {
        return Err(GeometryError::InvalidPose(
            "rotation block has a negative determinant (a mirrored frame); convert its axes first".into(),
        ));
    }
    let t = Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
    Ok(Isometry3::from_parts(t, UnitQuaternion::from_rotation_matrix(&nearest_rotation(&r))))
}

/// The rotation nearest to an almost-orthonormal matrix with a positive determinant, by the
/// iteration of Mueller et al. started from the identity; where that lands farther from the matrix
/// than the same iteration started from the matrix's own quaternion (Shepperd's method, stable at
/// every angle) by more than [`ROTATION_ORTHONORMALITY_TOLERANCE`], the latter. From the identity
/// the iteration stalls on half turns (a camera facing
/// back along an axis of the world) and returns another rotation; elsewhere both agree, and the
/// identity start keeps a pose read, written and read again the same to the last bit (near half
/// turns, to about 1e-12).
pub fn nearest_rotation(r: &Matrix3<f64>) -> Rotation3<f64> {
    let from_identity = Rotation3::from_matrix_eps(r, 1e-12, 100, Rotation3::identity());
    let off = |q: &Rotation3<f64>| (q.matrix() - r).abs().max();
    if off(&from_identity) <= ROTATION_ORTHONORMALITY_TOLERANCE {
        // The rule below keeps it whatever the other start gives: no need to try it.
        return from_identity;
    }
    // Of a matrix that is not quite orthonormal, the quaternion is not quite unit: normalised.
    let shepperd = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let guess = UnitQuaternion::new_normalize(*shepperd.quaternion()).to_rotation_matrix();
    let from_guess = Rotation3::from_matrix_eps(r, 1e-12, 100, guess);
    // Within the drift a loaded matrix may have, the identity start stands (a stall is off by ~1).
    if off(&from_identity) <= off(&from_guess) + ROTATION_ORTHONORMALITY_TOLERANCE {
        from_identity
    } else {
        from_guess
    }
}

/// A rigid pose from 16 numbers in row-major order (the layout of Replica `traj.txt` and `.pose.txt`).
pub fn pose_from_row_major(values: &[f64]) -> Result<Pose> {
    if values.len() != 16 {
        return Err(GeometryError::InvalidPose(format!("expected 16 values, got {}", values.len())));
    }
    pose_from_matrix(&Matrix4::from_row_slice(values))
}

/// A rigid pose from a translation (metres) and a quaternion given as `[qx, qy, qz, qw]`.
///
/// The quaternion is normalised; a zero or non-finite one is rejected, and so is a translation longer
/// than [`MAX_TRANSLATION_M`].
pub fn pose_from_translation_quaternion(translation: [f64; 3], xyzw: [f64; 4]) -> Result<Pose> {
    if translation.iter().chain(xyzw.iter()).any(|v| !v.is_finite()) {
        return Err(GeometryError::InvalidPose("non-finite translation or quaternion".into()));
    }
    check_translation(&Vector3::from(translation))?;
    let q = Quaternion::new(xyzw[3], xyzw[0], xyzw[1], xyzw[2]);
    let norm = q.norm();
    if norm < 1e-9 {
        return Err(GeometryError::InvalidPose("zero-length quaternion".into()));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(translation[0], translation[1], translation[2]),
        UnitQuaternion::from_quaternion(q / norm),
    ))
}

/// Interpolates between two poses: linear in translation, spherical in rotation; `t` in `[0, 1]`.
pub fn interpolate_pose(a: &Pose, b: &Pose, t: f64) -> Pose {
    a.lerp_slerp(b, t)
}

/// The world's up direction (opposite to gravity), a property of each dataset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldUp(Unit<Vector3<f64>>);

impl WorldUp {
    /// +Z up (Replica, ScanNet, most robot maps).
    pub fn z_up() -> Self {
        Self(Vector3::z_axis())
    }
    /// +Y up (Habitat-sim, OpenGL scenes).
    pub fn y_up() -> Self {
        Self(Vector3::y_axis())
    }
    /// -Y up: the world is the first camera's OpenCV frame with the camera held level (ICL-NUIM, TUM).
    pub fn minus_y_up() -> Self {
        Self(-Vector3::y_axis())
    }
    /// Up from a measured gravity direction (which points down), such as 7-Scenes' `gravity-direction.txt`.
    pub fn from_gravity(gravity_in_world: Vector3<f64>) -> Result<Self> {
        Self::from_up(-gravity_in_world)
    }
    /// Up from any non-zero finite vector.
    pub fn from_up(up: Vector3<f64>) -> Result<Self> {
        if !up.iter().all(|v| v.is_finite()) || up.norm() < 1e-9 {
            return Err(GeometryError::InvalidParameter(format!("up vector {up:?} is zero or not finite")));
        }
        // Scaled first: the norm of a vector with a component near f64::MAX overflows to infinity, and
        // dividing by it would give the zero vector.
        Ok(Self(Unit::new_normalize(up / up.amax())))
    }
    /// The unit up vector in world coordinates.
    pub fn up(&self) -> Unit<Vector3<f64>> {
        self.0
    }
    /// Height of a world point above the world origin along up, in metres.
    pub fn height_of(&self, point_in_world: &Vector3<f64>) -> f64 {
        self.0.dot(point_in_world)
    }
    /// A rotation `gravity_from_world` whose +Z is up: maps world points into a frame where
    /// boxes are aligned with gravity.
    pub fn gravity_from_world(&self) -> Rotation3<f64> {
        Rotation3::rotation_between(&self.0, &Vector3::z()).unwrap_or_else(|| {
            // up is exactly -Z: rotate half a turn about X.
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        })
    }
}

impl Default for WorldUp {
    fn default() -> Self {
        Self::z_up()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use proptest::prelude::*;

    #[test]
    fn a_translation_of_1e308_is_refused_by_every_pose_constructor() {
        let mut m = [1.0, 0.0, 0.0, 1e308, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let err = pose_from_row_major(&m).unwrap_err().to_string();
        assert!(err.contains("translation"), "{err}");
        assert!(pose_from_translation_quaternion([0.0, 1e308, 0.0], [0.0, 0.0, 0.0, 1.0]).is_err());
        let gl = Matrix4::from_row_slice(&m);
        assert!(world_from_camera_cv(&gl, CameraConvention::OpenGl).is_err());
        // Just beyond the bound is refused, the bound itself accepted.
        m[3] = MAX_TRANSLATION_M * (1.0 + 1e-9);
        assert!(pose_from_row_major(&m).is_err());
        m[3] = MAX_TRANSLATION_M;
        assert!(pose_from_row_major(&m).is_ok());
        assert!(
            pose_from_translation_quaternion([0.0, 0.0, -MAX_TRANSLATION_M], [0.0, 0.0, 0.0, 1.0]).is_ok()
        );
    }

    #[test]
    fn an_up_vector_with_a_huge_component_normalises_instead_of_vanishing() {
        // Found by the graph_json fuzz target: the norm of [0, 1e307, 1] overflows, and the vector
        // divided by it was zero, so a graph loaded but its saved file did not.
        let up = WorldUp::from_up(Vector3::new(0.0, 1e307, 1.0)).unwrap();
        assert!((up.up().y - 1.0).abs() < 1e-12 && up.up().iter().all(|v| v.is_finite()));
        assert!(WorldUp::from_up(Vector3::new(f64::MAX, f64::MAX, 0.0)).is_ok());
        assert!(WorldUp::from_up(Vector3::zeros()).is_err());
    }

    fn arbitrary_pose(rx: f64, ry: f64, rz: f64, t: [f64; 3]) -> Pose {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(rx, ry, rz),
        )
    }

    #[test]
    fn half_turns_and_near_half_turns_keep_their_rotation() {
        // A camera facing back along -x, pitched down (a half turn about an axis in the y-z plane),
        // as a synthetic trajectory's row-major pose writes it, and turns near and at 180 degrees
        // about other axes, slightly drifted from orthonormal.
        let facing_back = [
            -1.0,
            0.0,
            -1.8e-16,
            1.46,
            1.8e-16,
            0.218_229_6,
            -0.975_897_4,
            4.74,
            0.0,
            -0.975_897_4,
            -0.218_229_6,
            1.255,
            0.0,
            0.0,
            0.0,
            1.0,
        ];
        let p = pose_from_row_major(&facing_back).unwrap();
        let m = p.to_homogeneous();
        for (k, v) in facing_back.iter().enumerate().take(12) {
            assert!((m[(k / 4, k % 4)] - v).abs() < 1e-6, "entry {k}: {} for {v}", m[(k / 4, k % 4)]);
        }
        // Written out and read again, the pose stays (a served session replays the frames it stored;
        // to the last bit where the identity start converges, as the serve tests check on ICL).
        let again = pose_from_matrix(&p.to_homogeneous()).unwrap();
        assert!((again.to_homogeneous() - p.to_homogeneous()).abs().max() < 1e-9);
        for axis in [Vector3::x(), Vector3::new(0.3, -0.5, 0.8), Vector3::new(0.0, 0.7, 0.7)] {
            for angle in [3.0, 3.1, 3.13, std::f64::consts::PI] {
                let r = *Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix();
                let drifted = r + Matrix3::from_element(1e-9);
                let mut h = Matrix4::identity();
                h.fixed_view_mut::<3, 3>(0, 0).copy_from(&drifted);
                let got = pose_from_matrix(&h).unwrap().rotation.to_rotation_matrix();
                assert!((got.matrix() - r).abs().max() < 1e-6, "{angle} rad: {got} for {r}");
            }
        }
    }

    #[test]
    fn rejects_nan_and_bad_rows() {
        let mut m = Matrix4::identity();
        m[(0, 3)] = f64::NAN;
        assert!(pose_from_matrix(&m).is_err());
        let mut m = Matrix4::identity();
        m[(3, 0)] = 1.0;
        assert!(pose_from_matrix(&m).is_err());
        let m = Matrix4::from_diagonal(&nalgebra::Vector4::new(2.0, 1.0, 1.0, 1.0));
        assert!(pose_from_matrix(&m).is_err());
        let m = Matrix4::from_diagonal(&nalgebra::Vector4::new(-1.0, 1.0, 1.0, 1.0));
        assert!(pose_from_matrix(&m).is_err());
        assert!(pose_from_row_major(&[0.0; 15]).is_err());
        assert!(pose_from_translation_quaternion([0.0; 3], [0.0; 4]).is_err());
    }

    #[test]
    fn opengl_conversion_flips_y_and_z() {
        // An OpenGL camera's "up" (+y) and "back" (+z) become OpenCV -y and -z.
        let k = CameraConvention::OpenGl;
        assert_eq!(k.point_to_cv(&Vector3::new(1.0, 2.0, 3.0)), Vector3::new(1.0, -2.0, -3.0));
        assert!(k.is_right_handed());
        assert!(!CameraConvention::XRightYForwardZDown.is_right_handed());
    }

    #[test]
    fn paper_convention_maps_its_backprojection_to_opencv() {
        // The paper's X = (u-cx)/fx d, Y = d, Z = (v-cy)/fy d becomes OpenCV (x, y, z) = (X, Z, Y).
        let (xn, yn, d) = (0.3, -0.2, 2.5);
        let paper = Vector3::new(xn * d, d, yn * d);
        let cv = CameraConvention::XRightYForwardZDown.point_to_cv(&paper);
        assert_eq!(cv, Vector3::new(xn * d, yn * d, d));
    }

    #[test]
    fn converted_poses_move_points_identically() {
        // A point seen by the camera maps to the same world point whichever convention describes it.
        for convention in [CameraConvention::OpenGl, CameraConvention::XRightYForwardZDown] {
            let world_from_cv = arbitrary_pose(0.3, -0.7, 1.1, [1.0, 2.0, -0.5]);
            let cv_from_this = convention.cv_from_this();
            let mut world_from_this = world_from_cv.to_homogeneous();
            let r = world_from_this.fixed_view::<3, 3>(0, 0) * cv_from_this;
            world_from_this.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            let back = world_from_camera_cv(&world_from_this, convention).unwrap();
            assert!((back.to_homogeneous() - world_from_cv.to_homogeneous()).abs().max() < 1e-12);
            let p_cv = Vector3::new(0.2, -0.1, 3.0);
            let p_this = cv_from_this.transpose() * p_cv;
            let via_this = world_from_this.transform_point(&Point3::from(p_this));
            let via_cv = back.transform_point(&Point3::from(p_cv));
            assert!((via_this - via_cv).norm() < 1e-9, "{convention:?}: {via_this} vs {via_cv}");
        }
    }

    #[test]
    fn gravity_frame_maps_up_to_z() {
        for up in [
            WorldUp::z_up(),
            WorldUp::y_up(),
            WorldUp::minus_y_up(),
            WorldUp::from_up(-Vector3::z()).unwrap(),
        ] {
            let r = up.gravity_from_world();
            assert!((r * up.up().into_inner() - Vector3::z()).norm() < 1e-12);
        }
        let seven_scenes = WorldUp::from_gravity(Vector3::new(-0.0089, 0.9044, 0.4265)).unwrap();
        assert!(seven_scenes.up().y < -0.9);
    }

    proptest! {
        #[test]
        fn row_major_round_trip(rx in -3.0f64..3.0, ry in -1.5f64..1.5, rz in -3.0f64..3.0, tx in -10.0f64..10.0) {
            let p = arbitrary_pose(rx, ry, rz, [tx, -tx, 0.5]);
            let m = p.to_homogeneous();
            let values: Vec<f64> = m.transpose().iter().copied().collect();
            let q = pose_from_row_major(&values).unwrap();
            prop_assert!((q.to_homogeneous() - m).abs().max() < 1e-9);
        }

        #[test]
        fn interpolation_hits_endpoints(rx in -3.0f64..3.0, tx in -10.0f64..10.0) {
            let a = arbitrary_pose(0.0, 0.0, 0.0, [0.0; 3]);
            let b = arbitrary_pose(rx, 0.2, 0.1, [tx, 1.0, 2.0]);
            prop_assert!((interpolate_pose(&a, &b, 0.0).to_homogeneous() - a.to_homogeneous()).abs().max() < 1e-9);
            prop_assert!((interpolate_pose(&a, &b, 1.0).to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-9);
        }
    }
}
