//! The panel's pure part: no iceoryx2, no sockets, no clock of its own.
//!
//! - [`auth`]: who may use the panel (loopback, or a token).
//! - [`command`]: the POSTs parsed and checked.
//! - [`motion`]: jogs and nudges as plans within the limits.
//! - [`ops`]: the motion switch, and what a command sent waits for.
//! - [`task`]: tasks started, paused and cancelled from the page, and the planner's log.
//! - [`teach`]: the teach-and-repeat table.
//! - [`telemetry`]: the samples shaped for the browser, a rate limiter, the loop's lateness.
//! - [`image`]: the camera's bytes for the encoder, and what the mouse points at.
//! - [`fleet`]: the cells on the fleet's router, as the page lists them.

pub mod auth;
pub mod command;
pub mod fleet;
pub mod image;
pub mod motion;
pub mod ops;
pub mod task;
pub mod teach;
pub mod telemetry;
