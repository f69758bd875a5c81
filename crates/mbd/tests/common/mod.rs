#![allow(dead_code)]
use mbd::scene::Scene;
use mbd::simulate::{columns, run, Settings, Summary};
use std::path::Path;

/// A finished run: column names, rows, summary.
pub struct Run {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub summary: Summary,
}

impl Run {
    pub fn col(&self, name: &str) -> Vec<f64> {
        let k = self
            .columns
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[k]).collect()
    }
    pub fn total_energy(&self) -> Vec<f64> {
        let (k, p, d) = (
            self.col("energy.kinetic"),
            self.col("energy.potential"),
            self.col("energy.dissipated"),
        );
        (0..k.len()).map(|i| k[i] + p[i] + d[i]).collect()
    }
}

pub fn simulate(toml: &str) -> Run {
    try_simulate(toml).unwrap()
}

pub fn try_simulate(toml: &str) -> mbd::Result<Run> {
    let scene = Scene::from_toml(toml, Path::new("test.toml"))?;
    let (model, init) = scene.build("test.toml")?;
    let settings = Settings::from_spec(&scene.simulation);
    let mut rows = Vec::new();
    let summary = run(&model, &init, &settings, &mut |r| {
        rows.push(r.to_vec());
        Ok(())
    })?;
    Ok(Run {
        columns: columns(&model),
        rows,
        summary,
    })
}

/// Like [`try_simulate`] for a scene placed at `path` (its folder anchors `modal` paths).
pub fn run_scene_at(toml: &str, path: &Path) -> mbd::Result<Run> {
    std::fs::write(path, toml).unwrap();
    let scene = Scene::from_file(path)?;
    let (model, init) = scene.build(&path.display().to_string())?;
    let settings = Settings::from_spec(&scene.simulation);
    let mut rows = Vec::new();
    let summary = run(&model, &init, &settings, &mut |r| {
        rows.push(r.to_vec());
        Ok(())
    })?;
    Ok(Run {
        columns: columns(&model),
        rows,
        summary,
    })
}

impl Run {
    /// Value of column `name` in row `i`.
    pub fn at(&self, i: usize, name: &str) -> f64 {
        let k = self
            .columns
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows[i][k]
    }
}
