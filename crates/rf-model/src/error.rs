//! The error type of the physics crate.

use thiserror::Error;

/// Everything that can go wrong when building or evaluating the model.
///
/// Every variant names the offending field or argument and its value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// A parameter violates its rule (finite, positive, non-negative).
    #[error("invalid parameter {name} = {value}: must be {rule}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// The beam buckles under its own weight, the cage and the end mass:
    /// the generalised stiffness K22(κ) of eq. (7) is not positive somewhere in [0, 1].
    #[error(
        "the beam buckles: K22(kappa = {kappa}) = {k22} N/m <= 0 (eq. 7); \
         increase E or I_zB, or reduce l, m_K, m_E, rho or A"
    )]
    Buckling { kappa: f64, k22: f64 },
    /// Values that are each valid but whose combination overflows the model
    /// (e.g. a beam length so small that 1/l³ is infinite).
    #[error(
        "the parameter set gives a non-finite {quantity} = {value}: the magnitudes are extreme"
    )]
    NonFiniteModel { quantity: &'static str, value: f64 },
    /// κ outside [0, 1] or not finite.
    #[error(
        "invalid kappa = {0}: the normalised cage height must be finite and in [0, 1] (eq. 1)"
    )]
    InvalidKappa(f64),
    /// A non-finite or otherwise invalid argument.
    #[error("invalid argument {name} = {value}: {reason}")]
    InvalidArgument {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A matrix that must be invertible is not (e.g. a degenerate parameter set).
    #[error("singular matrix in {0}")]
    Singular(&'static str),
    /// A parameter file could not be parsed (unknown key, missing field, wrong type).
    #[error("parameter file: {0}")]
    Toml(String),
}

impl ModelError {
    /// `Ok` if `ok`, else [`ModelError::InvalidArgument`] naming the
    /// argument, its value and the rule it breaks.
    pub(crate) fn unless(
        ok: bool,
        name: &'static str,
        value: f64,
        reason: &'static str,
    ) -> Result<(), ModelError> {
        if ok {
            Ok(())
        } else {
            Err(ModelError::InvalidArgument {
                name,
                value,
                reason,
            })
        }
    }
}
