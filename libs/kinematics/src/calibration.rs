//! An arm's departure from its nominal geometry, and finding it from blocks the arm moved.
//!
//! A real Rexarm is not its DH table: each servo horn is mounted a little off the joint's zero,
//! and the brackets are cut and drilled to a millimetre (the seed's Table III measures up to
//! 4.2 mm between where FK puts the cup and where it is). [`ArmErrors`] holds that difference,
//! joint zero offsets and link-length errors; [`ArmErrors::apply`] gives the arm it describes.
//!
//! [`fit`] finds it from transfers ([`Transfer`]): a block the camera saw, picked at measured
//! joints, set down at measured joints and seen again. The block rides the cup rigidly, so where
//! it lands is `F(q_place) F(q_pick)^-1` applied to where it was, with `F` the true arm's FK; the
//! errors that make that product agree with the camera, in the least-squares sense with a prior
//! on their size (a maximum a posteriori estimate, so that what the transfers cannot tell apart
//! stays at zero instead of wandering), are the calibration.

use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::GeometryError;
use crate::{Arm, DhTable, FrameSet, JOINTS, Joints};

/// Number of link lengths [`ArmErrors`] perturbs: l01, l2, l34, d56, a6.
pub const LINKS: usize = 5;
/// Number of parameters a fit estimates: six zero offsets and five link errors.
pub const PARAMETERS: usize = JOINTS + LINKS;

/// How a real arm differs from its table.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmErrors {
    /// Physical joint angle minus the motor-frame angle the servo reports, per joint, rad.
    pub zero_rad: Joints,
    /// True minus nominal length of l01, l2, l34, d56 and a6, mm.
    pub link_mm: [f64; LINKS],
}

impl ArmErrors {
    /// No error: the arm is its table.
    pub const NONE: ArmErrors = ArmErrors {
        zero_rad: [0.0; JOINTS],
        link_mm: [0.0; LINKS],
    };

    /// The arm these errors make of `nominal`: both DH tables with the zero offsets added to
    /// their theta offsets and the link lengths changed, the limits (motor frame) kept. Its FK of
    /// a servo reading is where that arm's cup is; its IK gives the readings that put it there.
    ///
    /// # Errors
    ///
    /// [`GeometryError`] when a length would no longer be positive or a value is not finite.
    pub fn apply(&self, nominal: &Arm) -> Result<Arm, GeometryError> {
        let change = |table: &DhTable| -> DhTable {
            let mut t = *table;
            for (row, zero) in t.iter_mut().zip(self.zero_rad) {
                row.theta_offset_rad += zero;
            }
            t[0].d_mm += self.link_mm[0];
            t[1].a_mm += self.link_mm[1];
            t[3].d_mm += self.link_mm[2];
            t[5].d_mm += self.link_mm[3];
            // The table's a of the last row is -a6.
            t[5].a_mm -= self.link_mm[4];
            t
        };
        Arm::from_tables(
            change(nominal.table(FrameSet::Bent)),
            change(nominal.table(FrameSet::Upright)),
            *nominal.limits(),
        )
    }

    /// The parameters as one vector: zero offsets (rad), then link errors (mm).
    pub fn to_params(&self) -> [f64; PARAMETERS] {
        std::array::from_fn(|i| {
            if i < JOINTS {
                self.zero_rad[i]
            } else {
                self.link_mm[i - JOINTS]
            }
        })
    }

    /// The inverse of [`ArmErrors::to_params`].
    pub fn from_params(p: &[f64; PARAMETERS]) -> Self {
        Self {
            zero_rad: std::array::from_fn(|i| p[i]),
            link_mm: std::array::from_fn(|i| p[JOINTS + i]),
        }
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.to_params().iter().all(|v| v.is_finite())
    }
}

/// A block's pose as the camera gives it: a point of the block and its yaw.
///
/// The point is the one the cup holds: the centre of the gripped face (the seal pulls that
/// face flush to the cup, so it is the point that rides the cup exactly). For top grips and
/// top placements that is the top face's centre before and after.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockPose {
    /// The held point, world, mm.
    pub centre_mm: [f64; 3],
    /// Yaw about the world z axis, rad (a cube's yaw is known modulo a quarter turn).
    pub yaw_rad: f64,
}

/// One block moved: seen, picked, set down, seen again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transfer {
    /// The joints (motor frame, as the servos read) when the cup sealed on the block.
    pub pick_q_rad: Joints,
    /// The joints when the cup let it go.
    pub place_q_rad: Joints,
    /// Where the camera saw it before the pick.
    pub before: BlockPose,
    /// Where the camera saw it after the place.
    pub after: BlockPose,
}

/// The prior and the noise a fit assumes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Spread of a joint's zero offset before any transfer is seen, rad (one sigma).
    pub zero_sigma_rad: f64,
    /// Spread of a link's length error, mm.
    pub link_sigma_mm: f64,
    /// The camera's and the set-down's noise on a block's x and y, mm.
    pub xy_sigma_mm: f64,
    /// ... and on its yaw, rad.
    pub yaw_sigma_rad: f64,
    /// Gauss-Newton iterations at most.
    pub iterations: usize,
    /// The fit is kept only when its leave-one-out RMS miss is at most this share of the
    /// nominal arm's: a fit that predicts the moves it did not see no better is fitting the
    /// camera's own error, not the arm's, and would move the aim as much as it gains.
    pub max_holdout_ratio: f64,
}

impl Default for FitOptions {
    /// Offsets of up to 1.5 deg and lengths to 1 mm (a uniform spread's sigma is its half-width
    /// over sqrt 3, widened by half so a real arm a little worse is not pulled in), the detector's
    /// 1 mm and 1 deg.
    fn default() -> Self {
        Self {
            zero_sigma_rad: 0.87f64.to_radians(),
            link_sigma_mm: 0.3,
            xy_sigma_mm: 1.0,
            yaw_sigma_rad: 1.0f64.to_radians(),
            iterations: 20,
            max_holdout_ratio: 0.8,
        }
    }
}

/// What a fit found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fit {
    /// The errors to plan with: the fit's when it was accepted, else none (the nominal arm).
    pub errors: ArmErrors,
    /// The errors the fit found, accepted or not.
    pub fitted: ArmErrors,
    /// Whether the fit predicts moves it did not see better than the nominal arm
    /// ([`FitOptions::max_holdout_ratio`]).
    pub accepted: bool,
    /// RMS miss of each transfer predicted by a fit of the others (leave-one-out), mm.
    pub rms_holdout_mm: f64,
    /// RMS distance between where each block was seen and where the nominal arm says it went, mm.
    pub rms_nominal_mm: f64,
    /// ... and where the fitted arm says it went, mm.
    pub rms_fitted_mm: f64,
    /// Largest such distance with the fitted arm, mm.
    pub max_fitted_mm: f64,
    /// Per transfer, x, y (mm) and yaw (rad) of seen minus predicted, fitted arm.
    pub residuals: Vec<[f64; 3]>,
}

/// Why a fit could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Fewer transfers than the fit needs to say anything.
    #[error("{got} transfers, at least {need} are needed")]
    TooFew {
        /// Transfers given.
        got: usize,
        /// Transfers needed.
        need: usize,
    },
    /// A transfer holds a value that is not finite.
    #[error("transfer {index}: a joint or a pose is not finite")]
    NonFinite {
        /// Its index.
        index: usize,
    },
    /// The arm a step would make is not an arm (a length not positive).
    #[error("the fit left the arm's geometry: {0}")]
    Geometry(#[from] GeometryError),
    /// The normal equations could not be solved.
    #[error("the fit's normal equations are singular")]
    Singular,
}

/// Fewest transfers [`fit`] accepts.
pub const MIN_TRANSFERS: usize = 4;

/// Where `arm` says a block seen at `before` went: `F(place) F(pick)^-1 before`, as x, y and yaw
/// (the yaw of whichever of the carried cube's axes lies nearest the board: a cube set down on
/// another face shows that one's edges).
pub fn predict(arm: &Arm, t: &Transfer) -> [f64; 3] {
    let pick = arm.fk(&t.pick_q_rad);
    let place = arm.fk(&t.place_q_rad);
    let p = Vector3::from(t.before.centre_mm);
    let local = pick.inverse().transform_point(&p);
    let landed = place.transform_point(&local);
    let carried = place.rotation
        * pick.rotation.inverse()
        * nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), t.before.yaw_rad);
    let m = carried.matrix();
    let axis = (0..3)
        .map(|k| m.column(k).into_owned())
        .min_by(|a, b| a.z.abs().total_cmp(&b.z.abs()))
        .unwrap_or_else(Vector3::x);
    [landed.x, landed.y, axis.y.atan2(axis.x)]
}

/// The cup's miss at each of `targets_mm`: where `true_arm` puts the cup when `model` aims it
/// top-down there (yaw 0, IK from zero joints), minus the target, mm; targets `model` cannot
/// reach are left out. What a calibration buys, judged against an arm whose truth is known.
pub fn cup_misses<'a>(
    model: &'a Arm,
    true_arm: &'a Arm,
    targets_mm: impl IntoIterator<Item = [f64; 3]> + 'a,
) -> impl Iterator<Item = Vector3<f64>> + 'a {
    targets_mm.into_iter().filter_map(move |p| {
        let target = crate::grasp::top_down(p, 0.0);
        let solved = crate::ik::solve(model, &target, &[0.0; JOINTS]).ok()?;
        Some(true_arm.fk(&solved.best()).translation_mm - target.translation_mm)
    })
}

/// RMS distance, across the board, between where each block of `transfers` was seen after its
/// move and where `arm` says it went, mm (0 for none).
pub fn rms_miss_mm(arm: &Arm, transfers: &[Transfer]) -> f64 {
    rms_xy_mm(transfers.iter().map(|t| residual(arm, t)))
}

/// RMS of the x, y part of residuals (x, y, yaw), mm (0 for none).
fn rms_xy_mm(residuals: impl IntoIterator<Item = [f64; 3]>) -> f64 {
    let (sum, n) = residuals.into_iter().fold((0.0, 0usize), |(s, n), e| {
        (s + e[0] * e[0] + e[1] * e[1], n + 1)
    });
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

/// A yaw difference folded onto a quarter turn's symmetry: -pi/4..pi/4.
fn quarter_wrap(d_rad: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    d_rad - q * (d_rad / q).round()
}

/// Seen minus predicted: x, y (mm) and yaw (rad, quarter-wrapped).
fn residual(arm: &Arm, t: &Transfer) -> [f64; 3] {
    let p = predict(arm, t);
    [
        t.after.centre_mm[0] - p[0],
        t.after.centre_mm[1] - p[1],
        quarter_wrap(t.after.yaw_rad - p[2]),
    ]
}

/// The MAP estimate of the errors of `nominal` from `transfers` (Gauss-Newton on the weighted
/// residuals and the prior, numerical Jacobian).
///
/// # Errors
///
/// [`FitError`]: too few transfers, a value not finite, normal equations singular.
pub fn fit(nominal: &Arm, transfers: &[Transfer], opts: &FitOptions) -> Result<Fit, FitError> {
    if transfers.len() < MIN_TRANSFERS {
        return Err(FitError::TooFew {
            got: transfers.len(),
            need: MIN_TRANSFERS,
        });
    }
    for (index, t) in transfers.iter().enumerate() {
        let finite = t
            .pick_q_rad
            .iter()
            .chain(&t.place_q_rad)
            .all(|v| v.is_finite())
            && [t.before, t.after]
                .iter()
                .all(|b| b.centre_mm.iter().all(|v| v.is_finite()) && b.yaw_rad.is_finite());
        if !finite {
            return Err(FitError::NonFinite { index });
        }
    }
    // A transfer the model cannot explain (a block nudged by the cup before it sealed, or
    // knocked after it was set down) would pull the fit: fit, drop what misses by more than
    // three times the median miss (and 3 mm), fit again on the rest.
    let all: Vec<usize> = (0..transfers.len()).collect();
    let mut p = solve(nominal, transfers, &all, opts)?;
    let arm = ArmErrors::from_params(&p).apply(nominal)?;
    let misses: Vec<f64> = transfers
        .iter()
        .map(|t| {
            let e = residual(&arm, t);
            e[0].hypot(e[1])
        })
        .collect();
    let mut sorted = misses.clone();
    sorted.sort_by(f64::total_cmp);
    let limit = (3.0 * sorted[sorted.len() / 2]).max(3.0);
    let kept: Vec<usize> = all
        .iter()
        .copied()
        .filter(|&i| misses[i] <= limit)
        .collect();
    let used = if kept.len() < transfers.len() && kept.len() >= MIN_TRANSFERS {
        p = solve(nominal, transfers, &kept, opts)?;
        kept
    } else {
        all
    };
    let errors = ArmErrors::from_params(&p);
    let fitted = errors.apply(nominal)?;
    let residuals: Vec<[f64; 3]> = transfers.iter().map(|t| residual(&fitted, t)).collect();
    let rms_nominal_mm = rms_miss_mm(nominal, transfers);
    // Judged on the transfers the fit used, against the nominal arm on the same ones.
    let used_nominal_mm = rms_xy_mm(used.iter().map(|&i| residual(nominal, &transfers[i])));
    let rms_holdout_mm = holdout_rms_mm(nominal, transfers, &used, opts)?;
    let accepted = rms_holdout_mm <= opts.max_holdout_ratio * used_nominal_mm;
    Ok(Fit {
        errors: if accepted { errors } else { ArmErrors::NONE },
        fitted: errors,
        accepted,
        rms_holdout_mm,
        rms_nominal_mm,
        rms_fitted_mm: rms_xy_mm(residuals.iter().copied()),
        max_fitted_mm: residuals
            .iter()
            .map(|e| e[0].hypot(e[1]))
            .fold(0.0, f64::max),
        residuals,
    })
}

mod file;
pub use file::{ArmCalibrationFile, MAX_LINK_ERROR_MM, MAX_ZERO_OFFSET_DEG, load_arm};

/// The RMS miss of each transfer of `kept` as predicted by a fit of the others of `kept`, mm:
/// what the fit would do on moves it has not seen.
fn holdout_rms_mm(
    nominal: &Arm,
    transfers: &[Transfer],
    kept: &[usize],
    opts: &FitOptions,
) -> Result<f64, FitError> {
    let mut misses = Vec::with_capacity(kept.len());
    for &out in kept {
        let others: Vec<usize> = kept.iter().copied().filter(|&i| i != out).collect();
        let arm =
            ArmErrors::from_params(&solve(nominal, transfers, &others, opts)?).apply(nominal)?;
        misses.push(residual(&arm, &transfers[out]));
    }
    Ok(rms_xy_mm(misses))
}

/// Gauss-Newton on the weighted residuals of the transfers `use_` and the prior.
fn solve(
    nominal: &Arm,
    transfers: &[Transfer],
    use_: &[usize],
    opts: &FitOptions,
) -> Result<[f64; PARAMETERS], FitError> {
    let weights = [
        1.0 / opts.xy_sigma_mm,
        1.0 / opts.xy_sigma_mm,
        1.0 / opts.yaw_sigma_rad,
    ];
    let prior: [f64; PARAMETERS] = std::array::from_fn(|i| {
        1.0 / if i < JOINTS {
            opts.zero_sigma_rad
        } else {
            opts.link_sigma_mm
        }
    });
    let rows = 3 * use_.len() + PARAMETERS;
    // The weighted residual vector of the parameters `p`: observations, then the prior.
    let weighted = |p: &[f64; PARAMETERS]| -> Result<DVector<f64>, FitError> {
        let arm = ArmErrors::from_params(p).apply(nominal)?;
        let mut r = DVector::zeros(rows);
        for (k, t) in use_.iter().map(|&i| &transfers[i]).enumerate() {
            let e = residual(&arm, t);
            for j in 0..3 {
                r[3 * k + j] = weights[j] * e[j];
            }
        }
        for j in 0..PARAMETERS {
            r[3 * use_.len() + j] = prior[j] * p[j];
        }
        Ok(r)
    };
    let mut p = [0.0; PARAMETERS];
    let mut r = weighted(&p)?;
    for _ in 0..opts.iterations {
        let mut jac = DMatrix::zeros(rows, PARAMETERS);
        for j in 0..PARAMETERS {
            // Steps of 1e-6 rad and 1e-4 mm: well above rounding, well inside linearity.
            let h = if j < JOINTS { 1e-6 } else { 1e-4 };
            let (mut hi, mut lo) = (p, p);
            hi[j] += h;
            lo[j] -= h;
            let d = (weighted(&hi)? - weighted(&lo)?) / (2.0 * h);
            jac.set_column(j, &d);
        }
        let normal = jac.transpose() * &jac;
        let step = normal
            .cholesky()
            .ok_or(FitError::Singular)?
            .solve(&(-jac.transpose() * &r));
        let next: [f64; PARAMETERS] = std::array::from_fn(|j| p[j] + step[j]);
        let r_next = weighted(&next)?;
        let better = r_next.norm_squared() <= r.norm_squared();
        if better {
            p = next;
            r = r_next;
        }
        if !better || step.norm() < 1e-10 {
            break;
        }
    }
    Ok(p)
}

#[cfg(test)]
mod tests;
