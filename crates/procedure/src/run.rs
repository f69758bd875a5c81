//! A finished simulation in memory ([`Run`]: named columns, rows, summary) and in its run
//! folder (`results.csv`, `summary.json`, docs/scene-file.md).

use crate::Result;
use std::path::Path;

/// A finished run: the output columns, one row per output time, and the run's summary.
pub struct Run {
    pub cols: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub summary: mbd::simulate::Summary,
}

impl Run {
    /// A column by name; NaN in every row if the run has no such column.
    pub fn col(&self, name: &str) -> Vec<f64> {
        match self.cols.iter().position(|c| c == name) {
            Some(k) => self.rows.iter().map(|r| r[k]).collect(),
            None => vec![f64::NAN; self.rows.len()],
        }
    }

    pub fn time(&self) -> Vec<f64> {
        self.col("time")
    }

    /// Reads a run folder's `results.csv` and `summary.json` back.
    pub fn read(dir: &Path) -> Result<Run> {
        let csv = std::fs::read_to_string(dir.join("results.csv"))?;
        let mut lines = csv.lines();
        let cols: Vec<String> = lines
            .next()
            .ok_or("empty results.csv")?
            .split(',')
            .map(str::to_string)
            .collect();
        let mut rows = Vec::new();
        for l in lines {
            let r: std::result::Result<Vec<f64>, _> =
                l.split(',').map(|x| x.parse::<f64>()).collect();
            let r = r?;
            if r.len() != cols.len() {
                return Err("results.csv: a short row".into());
            }
            rows.push(r);
        }
        let summary = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
        Ok(Run {
            cols,
            rows,
            summary,
        })
    }

    /// Writes `results.csv` (9 significant digits) and `summary.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let mut csv = self.cols.join(",");
        csv.push('\n');
        for r in &self.rows {
            csv.push_str(
                &r.iter()
                    .map(|v| format!("{v:.9e}"))
                    .collect::<Vec<_>>()
                    .join(","),
            );
            csv.push('\n');
        }
        crate::write_text(&dir.join("results.csv"), &csv)?;
        crate::write_text(
            &dir.join("summary.json"),
            &serde_json::to_string_pretty(&self.summary)?,
        )
    }
}
