//! The procedure of the paper's Fig. 2 (Chae, Park, Kim: flexible multibody analysis by
//! component mode synthesis) as functions on typed values, for any structure whose
//! scenes a [`Scenes`] value writes:
//!
//! | Fig. 2 step | function | result |
//! |---|---|---|
//! | (before 1) FE modes, interface nodes held | [`steps::panel_modes`] | [`PanelModes`] |
//! | (before 1) modal body, normal modes | [`steps::normal_body`] | [`modes::ModalBody`] |
//! | 1. rigid run; it shows the redundancy | [`steps::rigid_run`], [`steps::redundant_joints`] | [`RigidRun`], [`Redundancy`] |
//! | 2. normal modes only | [`steps::normal_run`] | [`NormalRun`] |
//! | 3. rank the joint reactions (body axes) | [`steps::rank_interface_reactions`] | [`Ranking`] |
//! | 3. the Table-1 load cases and their static modes | [`steps::select_load_cases`], [`steps::static_body`] | [`Selection`], [`StaticBody`] |
//! | 4. convergence on the number of normal modes | [`convergence::convergence_test`] | [`Convergence`] |
//! | 5. final model and runs | [`steps::final_runs`] | [`FinalRuns`] |
//!
//! [`steps::run`] composes them into a [`Report`]; rendering it (markdown, plots, VTK) is
//! the caller's (`cargo xtask pipeline`, `cargo xtask procedure`). [`file`] reads the same
//! values from a procedure file (docs/procedure-file.md). Every reduction and simulation goes through a
//! [`Workspace`]: one folder with a content-hash cache of reductions and runs.

pub mod cases;
mod common;
pub mod convergence;
pub mod criteria;
pub mod file;
pub mod reactions;
pub mod run;
pub mod spec;
pub mod steps;
pub mod workspace;

pub use cases::{body_file, body_file_with_stress, table1_cases, LoadCase, COMPONENTS};
pub use criteria::Criterion;
pub use file::{FileScenes, ProcedureFile};
pub use run::Run;
pub use spec::{
    Case, Edge, FinalCase, FlexUse, FlexibleModel, Implicit, ImplicitMethod, Interface, Monitor,
    Procedure, ReactionGroup, Scenes, Thresholds,
};
pub use steps::{
    Convergence, ConvergenceRow, Errors, FinalRuns, GroundPair, NormalRun, PanelModes, Ranking,
    Redundancy, Report, RigidRun, Selection, StageTime, StaticBody, STAGES,
};
pub use workspace::{Cache, Job, RowSink, RowWriter, Workspace, INTERRUPTED};

/// The error of every step: a message that names the stage and the run.
pub type Error = Box<dyn std::error::Error + Send + Sync>;
pub type Result<T> = std::result::Result<T, Error>;

/// Writes text atomically (temp file + rename).
pub(crate) fn write_text(path: &std::path::Path, text: &str) -> Result<()> {
    fem::io::write_atomic(path, text.as_bytes())?;
    Ok(())
}
