//! What the steps share: the stage names, the reducer of the flexible component, the
//! jobs of the primary scene and the selection of static-mode components (steps 3 to 5
//! use them; the steps module re-exports them).

use crate::cases::{body_file_with_stress, LoadCase};
use crate::spec::{Case, FlexUse, Implicit, Procedure, Scenes};
use crate::workspace::{Job, Workspace};
use crate::Result;
use mbd::scene::ModesSpec;
use modes::ModalBody;
use std::path::Path;

/// The stages, as errors and the report name them.
pub const STAGES: [&str; 8] = [
    "panel modes (fem)",
    "modal body, normal modes",
    "rigid run",
    "normal-modes run",
    "static-mode selection",
    "convergence test",
    "final runs",
    "report",
];

pub(crate) fn stage_err(stage: &str, e: &dyn std::fmt::Display) -> String {
    format!("stage \"{stage}\": {e}")
}

/// The reductions' inputs besides the body file: the model's bytes and its mesh file's
/// (the cache key), and the model's absolute path (the body file's `model`).
pub struct Reducer {
    pub model_abs: String,
    pub inputs: Vec<u8>,
}

impl Reducer {
    pub fn new(model_file: &Path) -> Result<Self> {
        let model_abs = std::path::absolute(model_file)?.display().to_string();
        let mut inputs = std::fs::read(model_file)?;
        let mesh_file = std::str::from_utf8(&inputs)
            .ok()
            .and_then(|t| t.parse::<toml::Table>().ok())
            .and_then(|t| t.get("mesh")?.get("file")?.as_str().map(str::to_string));
        if let Some(f) = mesh_file {
            let dir = model_file.parent().unwrap_or(Path::new("."));
            inputs.extend(std::fs::read(dir.join(f)).unwrap_or_default());
        }
        Ok(Self { model_abs, inputs })
    }

    /// The modal body `NAME.modal` with `normal` fixed-interface modes and `cases`.
    pub fn reduce(
        &self,
        ws: &mut Workspace,
        p: &Procedure,
        name: &str,
        normal: usize,
        cases: &[LoadCase],
        stage: &str,
    ) -> Result<ModalBody> {
        let body = body_file_with_stress(
            &self.model_abs,
            &p.flexible.interfaces,
            normal,
            cases,
            p.flexible.stress.as_deref(),
        );
        ws.reduce(name, &body, &self.inputs, stage)
    }
}

pub(crate) fn primary_job(
    p: &Procedure,
    s: &dyn Scenes,
    ws: &Workspace,
    suffix: &str,
    f: &FlexUse,
) -> Job {
    Job::new(
        format!("{}_{suffix}", p.primary),
        s.scene(Case::Primary, f),
        vec![ws.dir.join(&f.modal)],
    )
}

/// The static-mode file of `n` normal modes: the largest set is stage 5's file (same name
/// and content, so the cache serves it).
pub(crate) fn static_file(p: &Procedure, n: usize, normal: usize) -> String {
    if n == normal {
        format!("{}_static", p.flexible.name)
    } else {
        format!("{}_s{n}", p.flexible.name)
    }
}

pub fn with_static<'a>(modal: String, i: Implicit, body: &'a ModalBody) -> FlexUse<'a> {
    FlexUse {
        modal,
        modes: ModesSpec::Named("all".into()),
        flexible: true,
        implicit: Some(i),
        body,
    }
}

/// The components that get static modes, and their Table-1 load cases.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// Indices into [`crate::COMPONENTS`].
    pub chosen: Vec<usize>,
    pub cases: Vec<LoadCase>,
    pub threshold: f64,
}
