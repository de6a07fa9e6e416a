//! Transport orders taken while the daemon runs.
//!
//! - [`settings`]: the `[orders]` section.
//! - [`segment`]: one planned order ([`Segment`]) and its planning, on the
//!   control thread: rf-traj's synchronous two-axis C4 move from the end of
//!   what is already planned, then its reference (u_d, x_d, κ) for the
//!   design parameters with the order's payload.
//! - [`runner`]: the cycle's side ([`OrderRunner`]): takes the plans off a
//!   preallocated ring in order, starts each in the engine (the reference
//!   and parameters change hands, nothing is allocated or freed), measures
//!   the move, reports [`Event`]s through a second ring and hands finished
//!   plans back through the retire ring.
//! - [`book`]: the control thread's order book ([`OrderBook`]): validation,
//!   acceptance, cancel, the queue listing, ETA and the event stream.
//!
//! See docs/daemon.md for the protocol.

pub mod book;
pub mod events;
pub mod runner;
pub mod segment;
pub mod settings;

pub use book::OrderBook;
pub use events::{Event, OrderFigures};
pub use runner::OrderRunner;
pub use segment::{plan, MoveRequest, Segment};
pub use settings::OrdersSection;
