//! Integration tests: one binary (ripgrep style), modules by subject.

mod dynamics;
mod util;
