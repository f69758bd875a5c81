//! The satellite preset and the developer tasks behind `cargo xtask`, as a library: the
//! binary (`main.rs`) parses the command line, and the Python package (`crates/py`) runs
//! the same pipeline and builds the same satellite scenes without a command line.
//!
//! - [`satellite`], [`fold`]: the paper's satellite (its configuration `satellite.toml`,
//!   the stowed geometry, the orbit and ground-test scenes, the procedure's inputs);
//! - [`pipeline`]: the main job, the paper's Fig. 2 on the satellite, with its report
//!   ([`paper`], [`paper_md`], [`design_loads`], [`plot`] render its sections);
//! - [`study`], [`bench`], [`bench_flex`], [`bench_kernels`], [`fuzz_scenes`],
//!   [`analytic`]: what accuracy costs in time, the peers, the random scenes.

pub mod analytic;
pub mod bench;
pub mod bench_flex;
pub mod bench_jacobian;
pub mod bench_kernels;
pub mod design_loads;
pub mod flex_peer;
pub mod fold;
pub mod fuzz_scenes;
pub mod paper;
pub mod paper_md;
pub mod pipeline;
pub mod plot;
pub mod satellite;
pub mod stiffening_runs;
pub mod study;
pub mod study_stiffening;

// The shared helpers are the command-line crate's; `crate::util` names them here too.
pub use flexmb_cli::util;
