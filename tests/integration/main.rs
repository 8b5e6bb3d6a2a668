//! Integration tests: one binary (ripgrep style), modules by subject.

mod dynamics;
mod util;
mod bad_input;
mod cli;
mod scenarios;
