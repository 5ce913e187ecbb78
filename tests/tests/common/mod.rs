//! Helpers shared by the system tests in this directory (each test file is its own crate and
//! uses only part of them, hence the `dead_code` allowance).

#![allow(dead_code)]

pub mod chromium;
pub mod panel;
