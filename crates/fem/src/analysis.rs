//! Modal analysis of a model end to end, and its JSON/CSV report (the `eigen` command's
//! output contract, documented in `docs/eigen-output.md`).

use crate::assembly::{assemble, SystemMatrices};
use crate::eigen::{self, EigenOptions, EigenSolution, SturmCheck};
use crate::model::Model;
use crate::Result;
use serde::Serialize;
use std::time::Instant;

/// A model's modes together with its matrices and timings.
pub struct ModalAnalysis {
    pub system: SystemMatrices,
    pub solution: EigenSolution,
    pub assembly_s: f64,
    pub total_s: f64,
}

/// Assembles the model and computes its lowest modes.
pub fn modal_analysis(model: &Model, opts: &EigenOptions) -> Result<ModalAnalysis> {
    let t0 = Instant::now();
    let system = assemble(model);
    let assembly_s = t0.elapsed().as_secs_f64();
    let solution = eigen::solve(&system.k, &system.m, opts)?;
    Ok(ModalAnalysis {
        system,
        solution,
        assembly_s,
        total_s: t0.elapsed().as_secs_f64(),
    })
}

/// One mode in the report.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct ModeReport {
    pub frequency_hz: f64,
    pub residual: f64,
    pub eigenvalue: f64,
    pub backward_error: f64,
}

/// Phase times, seconds (`assembly` is zero for external matrices).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct TimingReport {
    pub assembly: f64,
    pub factorization: f64,
    pub eigensolve: f64,
    pub total: f64,
    pub symbolic: f64,
    /// The Sturm check's own factorisation.
    pub sturm: f64,
    /// How long the solve waited for the Sturm check after Lanczos (`sturm` when it ran
    /// after, less when it ran beside Lanczos on a second core; 0 in reports written
    /// before this field).
    #[serde(default)]
    pub sturm_wait: f64,
    /// The part of `eigensolve` inside the Lanczos operator's applications (0 in reports
    /// written before this field).
    #[serde(default)]
    pub operator: f64,
}

/// The `eigen --json` object.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct EigenReport {
    pub dofs: usize,
    pub modes: Vec<ModeReport>,
    pub timing_s: TimingReport,
    pub sturm: Option<SturmReport>,
    pub units: String,
    pub shift: f64,
    /// Whether `shift` was chosen automatically (no `--shift` given).
    #[serde(default)]
    pub shift_automatic: bool,
    pub factor_nnz: usize,
    /// Floating-point operations of the numeric factorisation.
    #[serde(default)]
    pub factor_flops: f64,
    pub restarts: usize,
    pub block_applications: usize,
    /// Vectors per block application.
    #[serde(default)]
    pub block_size: usize,
}

/// Sturm check as reported.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct SturmReport {
    pub below: usize,
    pub returned: usize,
    pub ok: bool,
    pub tau: f64,
}

impl From<SturmCheck> for SturmReport {
    fn from(s: SturmCheck) -> Self {
        Self {
            below: s.below,
            returned: s.returned,
            ok: s.ok,
            tau: s.tau,
        }
    }
}

impl EigenReport {
    pub fn new(
        sol: &EigenSolution,
        dofs: usize,
        assembly_s: f64,
        total_s: f64,
        units: &str,
    ) -> Self {
        let f = sol.frequencies_hz();
        Self {
            dofs,
            modes: (0..f.len())
                .map(|i| ModeReport {
                    frequency_hz: f[i],
                    residual: sol.residuals[i],
                    eigenvalue: sol.eigenvalues[i],
                    backward_error: sol.backward_errors[i],
                })
                .collect(),
            timing_s: TimingReport {
                assembly: assembly_s,
                factorization: sol.timing.symbolic + sol.timing.factorization,
                eigensolve: sol.timing.eigensolve,
                total: total_s,
                symbolic: sol.timing.symbolic,
                sturm: sol.timing.sturm,
                sturm_wait: sol.timing.sturm_wait,
                operator: sol.timing.operator,
            },
            sturm: sol.sturm.map(Into::into),
            units: units.to_string(),
            shift: sol.shift,
            shift_automatic: sol.shift_automatic,
            factor_nnz: sol.factor_len,
            factor_flops: sol.factor_flops,
            restarts: sol.restarts,
            block_applications: sol.operator_applications,
            block_size: sol.block,
        }
    }

    /// `mode,frequency_hz,eigenvalue,residual` lines.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("mode,frequency_hz,eigenvalue,residual\n");
        for (i, m) in self.modes.iter().enumerate() {
            s.push_str(&format!(
                "{},{:.12e},{:.12e},{:.3e}\n",
                i + 1,
                m.frequency_hz,
                m.eigenvalue,
                m.residual
            ));
        }
        s
    }
}
