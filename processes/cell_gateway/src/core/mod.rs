//! The pure part: keys and cell ids, decimation on an injected clock, the JSON encoding, the
//! commands and when they are answered, the credentials files. No iceoryx2, no zenoh, no clock.

pub mod acl;
pub mod auth;
pub mod command;
pub mod encode;
pub mod keys;
pub mod throttle;
