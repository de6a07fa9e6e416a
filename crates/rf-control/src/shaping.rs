//! Input shaping in the planner: each move of a planned trajectory shaped
//! by a ZV or ZVD shaper on the first mode of the design model
//! (`rf_model::DesignModel::first_mode` with the configured cage term) at
//! the move's κ ([`ShaperKappa`]), then sampled again at t_s. The shaped
//! moves arrive later and every later move is delayed by the same amount
//! (`rf_traj::Plan::shaped`), so the shaper's cost shows as move time.

use crate::error::ControlError;
use crate::settings::shaping::{ShaperKappa, ShaperKind};
use crate::settings::ControllerConfig;
use rf_model::{DesignModel, Params};
use rf_traj::{Move, Plan, Shaper, Trajectory};
use std::borrow::Cow;

/// The shaper of a move for the design parameters `p` (`None` for a zero move).
pub fn move_shaper(
    m: &Move,
    p: &Params,
    cfg: &ControllerConfig,
) -> Result<Option<Shaper>, ControlError> {
    if cfg.shaper == ShaperKind::None || m.duration() <= 0.0 {
        return Ok(None);
    }
    let (k0, k1) = (m.from[1] / p.l, m.to[1] / p.l);
    let kappa = match cfg.shaper_kappa {
        ShaperKappa::Start => k0,
        ShaperKappa::Mean => 0.5 * (k0 + k1),
        ShaperKappa::End => k1,
    };
    let (f, zeta) = DesignModel::new(*p, cfg.cage_inertia).first_mode(kappa)?;
    Ok(Some(match cfg.shaper {
        ShaperKind::Zv => Shaper::zv(f, zeta)?,
        _ => Shaper::zvd(f, zeta)?,
    }))
}

/// Whether any move of `traj`'s plan is shaped.
pub fn is_shaped(traj: &Trajectory) -> bool {
    traj.moves().iter().any(|m| m.shaper.is_some())
}

/// `traj` shaped as `cfg` asks: itself without a shaper setting or if it is
/// already shaped, else its plan shaped move by move and sampled at its t_s.
/// Errors if shaping is asked for a trajectory without a plan.
pub fn shape_trajectory<'a>(
    traj: &'a Trajectory,
    p: &Params,
    cfg: &ControllerConfig,
) -> Result<Cow<'a, Trajectory>, ControlError> {
    if cfg.shaper == ShaperKind::None || is_shaped(traj) {
        return Ok(Cow::Borrowed(traj));
    }
    let plan: &Plan = traj.plan.as_ref().ok_or(ControlError::InvalidConfig {
        field: "shaper",
        value: f64::NAN,
        rule: "used with a planned trajectory (its moves are what is shaped)",
    })?;
    let shapers = plan
        .moves()
        .iter()
        .map(|m| move_shaper(m, p, cfg))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Cow::Owned(plan.shaped(&shapers)?.sample(traj.ts)?))
}
