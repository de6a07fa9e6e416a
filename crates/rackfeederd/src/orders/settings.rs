//! `[orders]`: transport orders over the control socket.

use crate::config::ConfigError;
use serde::Deserialize;

/// `[orders]`: with `enabled`, the daemon drives transport orders taken on
/// the control socket instead of playing the configured trajectory (whose
/// start is then only the home position and whose limits bound the moves).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OrdersSection {
    /// Take orders (the configured trajectory is not played).
    pub enabled: bool,
    /// Orders that may wait in the queue (besides the running one).
    pub capacity: usize,
    /// Default dwell after each arrival, during which the controller holds
    /// the target \[s\].
    pub dwell_s: f64,
    /// Largest payload an order may carry \[kg\] (default: the cage mass m_K).
    pub max_payload_kg: Option<f64>,
    /// Exit when idle with an empty queue after at least one order.
    pub exit_when_empty: bool,
}

impl Default for OrdersSection {
    fn default() -> Self {
        OrdersSection {
            enabled: false,
            capacity: 64,
            dwell_s: 0.5,
            max_payload_kg: None,
            exit_when_empty: false,
        }
    }
}

impl OrdersSection {
    /// Checks every field (named `orders.<field>` in the error).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=4096).contains(&self.capacity) {
            return Err(ConfigError::invalid(
                "orders.capacity",
                self.capacity,
                "must be in 1..=4096",
            ));
        }
        if !(self.dwell_s.is_finite() && (0.0..=60.0).contains(&self.dwell_s)) {
            return Err(ConfigError::invalid(
                "orders.dwell_s",
                self.dwell_s,
                "must be finite and in 0..=60 s",
            ));
        }
        if let Some(m) = self.max_payload_kg {
            if !(m.is_finite() && m >= 0.0) {
                return Err(ConfigError::invalid(
                    "orders.max_payload_kg",
                    m,
                    "must be finite and >= 0 kg",
                ));
            }
        }
        Ok(())
    }
}
