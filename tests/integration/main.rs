//! Integration tests: one binary (ripgrep style), modules by subject.

mod bad_input;
mod campaign;
mod cli;
mod controllers;
mod dynamics;
mod mavlink;
mod scenarios;
mod util;
