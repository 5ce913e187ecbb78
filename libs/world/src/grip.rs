//! The suction cup: when a grip forms, and what load breaks it (seed II-D).
//!
//! Geometry is in metres, in the solver's glam types.

use rapier3d_f64::glamx::{DQuat, DVec3};
use rapier3d_f64::math::Pose;

use crate::config::GripperModel;
use crate::convert::M_PER_MM;

/// Standard gravity, m/s^2, along -z.
pub(crate) const GRAVITY_M_S2: f64 = 9.81;

/// A grip that can form: which face of which block, and where the cup sits on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Contact {
    /// The gripped face's outward normal in the block frame (a unit axis, signed).
    pub face_normal_local: DVec3,
    /// Cup face distance from the block face, m (negative: pressed in).
    pub gap_m: f64,
    /// Angle between the cup axis and the face's inward normal, rad.
    pub angle_rad: f64,
    /// Offset of the cup centre from the face centre within the face, m.
    pub offset_m: f64,
    /// Share of the cup's lip that lies on the face, 0..=1.
    pub coverage: f64,
    /// Whether the rigid support bears on the same face.
    pub support_on_face: bool,
}

/// The six outward face normals of a cube, in its frame.
const FACES: [DVec3; 6] = [
    DVec3::X,
    DVec3::NEG_X,
    DVec3::Y,
    DVec3::NEG_Y,
    DVec3::Z,
    DVec3::NEG_Z,
];

/// Lip coverage along one face axis: 1 while the lip lies inside, falling linearly as it hangs over.
fn coverage_1d(offset_m: f64, half_m: f64, radius_m: f64) -> f64 {
    ((half_m - offset_m.abs() + radius_m) / (2.0 * radius_m)).clamp(0.0, 1.0)
}

/// The face of a block (pose, half size) the cup (pose, face at its origin, approach +z) can
/// grip now, if any: cup centre over the face, the face within `attach_distance_mm` (or at most
/// `lip_mm` pressed in, plus [`RIGID_SLOP_MM`]), axes within `attach_angle_rad`. The nearest such face wins.
pub(crate) fn find_contact(
    model: &GripperModel,
    cup: &Pose,
    block: &Pose,
    half_m: f64,
) -> Option<Contact> {
    let approach = cup.rotation * DVec3::Z;
    let support_dir = cup.rotation * DVec3::NEG_X;
    let centre_local = block.inverse_transform_point(cup.translation);
    let mut best: Option<Contact> = None;
    for n in FACES {
        let normal_world = block.rotation * n;
        let cos = (-approach).dot(normal_world).clamp(-1.0, 1.0);
        let angle_rad = cos.acos();
        if angle_rad > model.attach_angle_rad {
            continue;
        }
        let gap_m = centre_local.dot(n) - half_m;
        let deepest_mm = model.lip_mm + RIGID_SLOP_MM;
        if gap_m > model.attach_distance_mm * M_PER_MM || gap_m < -deepest_mm * M_PER_MM {
            continue;
        }
        let in_plane = centre_local - n * centre_local.dot(n);
        if in_plane.abs().max_element() > half_m {
            continue;
        }
        let radius_m = model.cup_radius_m();
        let (u, v) = face_axes(n);
        let coverage = coverage_1d(in_plane.dot(u), half_m, radius_m)
            * coverage_1d(in_plane.dot(v), half_m, radius_m);
        let support_on_face = model.support_offset_mm.is_some_and(|rho| {
            let s_local = block.rotation.inverse() * support_dir;
            let p = in_plane + (s_local - n * s_local.dot(n)) * rho * M_PER_MM;
            p.abs().max_element() <= half_m
        });
        let contact = Contact {
            face_normal_local: n,
            gap_m,
            angle_rad,
            offset_m: in_plane.length(),
            coverage,
            support_on_face,
        };
        if best.is_none_or(|b| contact.gap_m.abs() < b.gap_m.abs()) {
            best = Some(contact);
        }
    }
    best
}

/// How far past its lip the cup may be and still seal, mm: the lip flat on the face, the rigid cup
/// body bearing on it ([`crate::support`]: the servos' push presses it a few micrometres in).
const RIGID_SLOP_MM: f64 = 0.5;

/// How far past its lip the rigid cup may be pressed into a face and still count as on it, mm:
/// a cup that comes down a few millimetres low (an arm off its table) bears on the block with
/// its rim until the solver pushes the block aside.
const ON_FACE_PRESS_MM: f64 = 4.0;

/// Whether the cup is on one of the block's faces, coming down to grip it (or gripping it):
/// centred over the face, square to it, within the attach distance above it or pressed in by
/// up to the lip plus [`ON_FACE_PRESS_MM`].
pub(crate) fn on_face(model: &GripperModel, cup: &Pose, block: &Pose, half_m: f64) -> bool {
    let pressed = GripperModel {
        lip_mm: model.lip_mm + ON_FACE_PRESS_MM,
        ..*model
    };
    find_contact(&pressed, cup, block, half_m).is_some()
}

/// Two unit axes spanning the face with outward normal `n` (a signed unit axis).
fn face_axes(n: DVec3) -> (DVec3, DVec3) {
    if n.x.abs() > 0.5 {
        (DVec3::Y, DVec3::Z)
    } else if n.y.abs() > 0.5 {
        (DVec3::X, DVec3::Z)
    } else {
        (DVec3::X, DVec3::Y)
    }
}

/// Why a held block was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// The seal opened: the pull plus the peel moment exceeded what the covered cup holds
    /// (a grip far off centre, a side grip without the support, a hard jerk).
    Peeled,
    /// The block slid off the lip: the shear exceeded the lip's friction.
    Slid,
    /// Something pushed the block off the cup (a collision while held).
    Struck,
}

impl DropReason {
    /// Lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            DropReason::Peeled => "peeled",
            DropReason::Slid => "slid",
            DropReason::Struck => "struck",
        }
    }
}

/// The load on the cup of one held block, and what the cup can take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripLoad {
    /// Pull on the seal along the cup axis (support reaction included), N; negative presses.
    pub pull_n: f64,
    /// Shear in the face plane, N.
    pub shear_n: f64,
    /// Peel moment the seal carries after the support's share, N m.
    pub peel_nm: f64,
    /// What the covered, sealed cup can pull, N.
    pub capacity_n: f64,
    /// Whether the support is carrying part of the moment.
    pub supported: bool,
}

impl GripLoad {
    /// Seal criterion `pull + 4 |M| / r`, as a share of the capacity (above 1: it peels).
    pub fn peel_ratio(&self, model: &GripperModel) -> f64 {
        let r = model.cup_radius_m();
        (self.pull_n + 4.0 * self.peel_nm / r) / self.capacity_n.max(1e-12)
    }

    /// Whether the load breaks the grip, and how.
    pub fn failure(&self, model: &GripperModel) -> Option<DropReason> {
        if self.peel_ratio(model) > 1.0 {
            return Some(DropReason::Peeled);
        }
        if self.shear_n > model.cup_friction * (self.capacity_n - self.pull_n).max(0.0) {
            return Some(DropReason::Slid);
        }
        None
    }
}

/// The wrench the cup must apply to hold a block of `mass_kg` whose centre is at `com` while
/// that point accelerates at `accel_m_s2`, with the cup at `cup` (approach +z, support on -x)
/// and `vacuum_kpa` in it.
pub(crate) fn load(
    model: &GripperModel,
    contact: &Contact,
    cup: &Pose,
    com: DVec3,
    mass_kg: f64,
    accel_m_s2: DVec3,
    vacuum_kpa: f64,
) -> GripLoad {
    let n = cup.rotation * DVec3::Z;
    let gravity = DVec3::new(0.0, 0.0, -GRAVITY_M_S2);
    // Newton: m a = F_cup + m g.
    let force = (accel_m_s2 - gravity) * mass_kg;
    let moment = (com - cup.translation).cross(force);
    let mut pull = -force.dot(n);
    let shear = (force - n * force.dot(n)).length();
    let mut peel = moment - n * moment.dot(n);
    let mut supported = false;
    if let (Some(rho_mm), true) = (model.support_offset_mm, contact.support_on_face) {
        // The support pushes the face along +n at `rho` on the -x side: it can supply moment
        // along s x n, at the price of that much more pull on the seal.
        let s = cup.rotation * DVec3::NEG_X;
        let k = s.cross(n);
        let carried = peel.dot(k).max(0.0);
        if carried > 0.0 {
            supported = true;
            peel -= k * carried;
            pull += carried / (rho_mm * M_PER_MM);
        }
    }
    GripLoad {
        pull_n: pull,
        shear_n: shear,
        peel_nm: peel.length(),
        capacity_n: contact.coverage * model.pull_n(vacuum_kpa),
        supported,
    }
}

/// How far a held block has been pushed from where the cup holds it: (m, rad).
pub(crate) fn slip(expected: &Pose, actual: &Pose) -> (f64, f64) {
    let d = (actual.translation - expected.translation).length();
    let q: DQuat = (expected.rotation.inverse() * actual.rotation).normalize();
    (d, 2.0 * q.w.abs().min(1.0).acos())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn top_down_cup(x_mm: f64, y_mm: f64, z_mm: f64) -> Pose {
        // Approach -z (cup z down), x along world x.
        let rot = DQuat::from_rotation_x(std::f64::consts::PI);
        Pose::from_parts(DVec3::new(x_mm, y_mm, z_mm) * M_PER_MM, rot)
    }

    /// The default pump's steady vacuum in a sealed cup (`vacuum` tests), kPa.
    const STEADY_KPA: f64 = 15.86;

    #[test]
    fn centred_top_grip_uses_a_small_share_and_far_off_centre_peels() {
        let model = GripperModel::default();
        let half = 0.0175;
        let block = Pose::from_translation(DVec3::new(0.15, 0.0, half));
        let cup = top_down_cup(150.0, 0.0, 35.5);
        let c = find_contact(&model, &cup, &block, half).unwrap();
        assert_eq!(c.face_normal_local, DVec3::Z);
        assert!((c.coverage - 1.0).abs() < 1e-12);
        let l = load(
            &model,
            &c,
            &cup,
            block.translation,
            0.025,
            DVec3::ZERO,
            STEADY_KPA,
        );
        assert!(l.failure(&model).is_none());
        assert!(l.peel_ratio(&model) < 0.1, "{}", l.peel_ratio(&model));
        // 14 mm off centre along the cup's y axis (the support cannot help there) holds at
        // steady vacuum; 16 mm peels.
        for (off_mm, holds) in [(14.0, true), (16.0, false)] {
            let cup = top_down_cup(150.0, off_mm, 35.5);
            let c = find_contact(&model, &cup, &block, half).unwrap();
            let l = load(
                &model,
                &c,
                &cup,
                block.translation,
                0.025,
                DVec3::ZERO,
                STEADY_KPA,
            );
            assert_eq!(l.failure(&model).is_none(), holds, "{off_mm} mm: {l:?}");
        }
        // Half a second after the pump stopped (vacuum ~3 kPa), even the centred grip is gone.
        let cup = top_down_cup(150.0, 0.0, 35.5);
        let c = find_contact(&model, &cup, &block, half).unwrap();
        let l = load(&model, &c, &cup, block.translation, 0.025, DVec3::ZERO, 1.0);
        assert_eq!(l.failure(&model), Some(DropReason::Peeled));
    }

    #[test]
    fn no_contact_when_too_far_tilted_or_off_the_face() {
        let model = GripperModel::default();
        let half = 0.0175;
        let block = Pose::from_translation(DVec3::new(0.15, 0.0, half));
        assert!(find_contact(&model, &top_down_cup(150.0, 0.0, 40.0), &block, half).is_none());
        assert!(find_contact(&model, &top_down_cup(150.0, 19.0, 35.0), &block, half).is_none());
        let mut tilted = top_down_cup(150.0, 0.0, 35.0);
        tilted.rotation = DQuat::from_rotation_y(0.3) * tilted.rotation;
        assert!(find_contact(&model, &tilted, &block, half).is_none());
    }

    /// At the pump's steady vacuum (3.2 N) a side grip no longer peels at rest without the
    /// support, as the seed's did (II-D, Fig. 2a): its peel moment takes ~67 % of the grip, so
    /// it peels under a lift of 6 m/s^2, while the supported grip uses ~11 % and holds.
    #[test]
    fn side_grip_holds_a_carry_only_with_the_support_below() {
        let model = GripperModel::default();
        let half = 0.0175;
        let block = Pose::from_translation(DVec3::new(0.2, 0.0, half));
        // Cup approaching along +x, its x axis up (support below, on -x).
        let up = kinematics::grasp::side([182.5, 0.0, 17.5], 0.0, 0.0);
        let down = kinematics::grasp::side([182.5, 0.0, 17.5], 0.0, std::f64::consts::PI);
        let lift = DVec3::new(0.0, 0.0, 6.0);
        let ratio = |m: &GripperModel, pose, accel| {
            let cup = crate::convert::pose_from_se3(pose);
            let c = find_contact(m, &cup, &block, half).unwrap();
            load(m, &c, &cup, block.translation, 0.025, accel, STEADY_KPA).peel_ratio(m)
        };
        let bare = GripperModel {
            support_offset_mm: None,
            ..model
        };
        let supported = ratio(&model, &up, DVec3::ZERO);
        let above = ratio(&model, &down, DVec3::ZERO);
        let unsupported = ratio(&bare, &up, DVec3::ZERO);
        assert!(supported < 0.15, "{supported}");
        assert!((0.6..0.75).contains(&above), "{above}");
        assert!((0.6..0.75).contains(&unsupported), "{unsupported}");
        assert!(ratio(&model, &up, lift) < 0.25);
        assert!(ratio(&model, &down, lift) > 1.0);
        assert!(ratio(&bare, &up, lift) > 1.0);
    }
}
