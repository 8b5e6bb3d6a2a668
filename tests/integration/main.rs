//! Integration tests: one binary (ripgrep style), modules by subject.

mod bad_input;
mod campaign;
mod cli;
mod compare_script;
mod controllers;
mod daemon;
mod distill_core;
mod distill_sop;
mod dynamics;
mod envelope;
mod faults;
mod go_around;
mod history;
mod landing;
mod lateral;
mod layers;
mod link;
mod mavlink;
mod onnx;
mod ops_suites;
mod readme;
mod replay;
mod scenarios;
mod sensor;
mod statustext;
mod util;
