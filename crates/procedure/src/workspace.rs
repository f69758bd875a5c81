//! The procedure's folder: its reductions (`NAME.body.toml`, `NAME.modal`) and runs
//! (`runs/NAME/`), each behind a content-hash cache entry. An entry's key is the FNV-1a
//! hash of everything its result depends on (the body file and the model and mesh bytes;
//! the scene text and the modal files it reads) and this build's version; the entry also
//! records the hashes of its output files, so a truncated or edited output is a miss and
//! is recomputed, never used.
//!
//! The cache lives here, not in the command line, because every caller of the procedure
//! (the satellite preset, a procedure file, a test) reruns it after a change and wants
//! only what changed recomputed; the folder layout is the procedure's output contract.

use crate::{write_text, Result, Run};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Hits and misses of the cache so far.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cache {
    pub hits: usize,
    pub misses: usize,
}

fn hash(parts: &[&[u8]]) -> u64 {
    let version = concat!(
        env!("CARGO_PKG_NAME"),
        " ",
        env!("CARGO_PKG_VERSION"),
        " cache 1"
    );
    let mut all: Vec<&[u8]> = vec![version.as_bytes()];
    all.extend_from_slice(parts);
    modes::modal_file::fnv1a64(&all)
}

fn file_hash(path: &Path) -> Option<u64> {
    std::fs::read(path)
        .ok()
        .map(|b| modes::modal_file::fnv1a64(&[&b]))
}

/// True if `meta` records `key` and every output still has its recorded hash.
fn valid(meta: &Path, key: u64, outputs: &[PathBuf]) -> bool {
    let Ok(text) = std::fs::read_to_string(meta) else {
        return false;
    };
    let mut words = text.split_whitespace();
    if words.next() != Some(format!("{key:016x}").as_str()) {
        return false;
    }
    outputs.iter().all(|o| match (words.next(), file_hash(o)) {
        (Some(w), Some(h)) => w == format!("{h:016x}"),
        _ => false,
    })
}

fn record(meta: &Path, key: u64, outputs: &[PathBuf]) -> Result<()> {
    let mut text = format!("{key:016x}");
    for o in outputs {
        text.push_str(&format!(
            " {:016x}",
            file_hash(o).ok_or("cache: an output vanished")?
        ));
    }
    write_text(meta, &text)
}

/// Something written from a run's output rows beside `results.csv` (the command line's
/// VTK series of the deformed bodies). Its files enter the run's cache entry.
pub trait RowWriter: Send + Sync {
    /// The files it writes into `dir` (checked by the cache).
    fn outputs(&self, dir: &Path) -> Vec<PathBuf>;
    /// A sink for one run's rows, or None if there is nothing to write for this model.
    fn open(
        &self,
        model: &mbd::model::Model,
        cols: &[String],
        dir: &Path,
    ) -> Result<Option<Box<dyn RowSink>>>;
}

/// One run's rows into a [`RowWriter`]'s files: every tenth output row, then `finish`.
pub trait RowSink {
    fn row(&mut self, model: &mbd::model::Model, row: &[f64]) -> Result<()>;
    fn finish(&mut self) -> Result<()>;
}

/// One simulation: run name, scene (modal paths relative to the workspace) and its text
/// (what is written and what the cache key hashes), the folder of the row writer's
/// output (None: no such output), the files it reads.
pub struct Job {
    pub name: String,
    pub scene: mbd::scene::Scene,
    pub text: String,
    pub series: Option<PathBuf>,
    pub deps: Vec<PathBuf>,
}

impl Job {
    /// A job without the row writer's output.
    pub fn new(name: String, scene: mbd::scene::Scene, deps: Vec<PathBuf>) -> Self {
        let text = toml::to_string(&scene).expect("a scene serialises to TOML");
        Self {
            name,
            scene,
            text,
            series: None,
            deps,
        }
    }
}

/// A run's cache entry: its folder `dir/runs/NAME`, the key of its inputs (scene text,
/// the series flag, the bytes of the modal files it reads) and its outputs.
struct RunEntry {
    dir: PathBuf,
    key: u64,
    meta: PathBuf,
    outputs: Vec<PathBuf>,
}

/// The procedure's folder, its cache and the optional row writer.
pub struct Workspace {
    pub dir: PathBuf,
    pub cache: Cache,
    writer: Option<Box<dyn RowWriter>>,
    /// Set from outside (Ctrl-C in the Python package) to end the procedure: a run in
    /// progress stops at its next step and nothing stopped is cached.
    stop: Arc<AtomicBool>,
}

/// The error of a run or reduction ended by [`Workspace::with_stop`]'s flag.
pub const INTERRUPTED: &str = "interrupted";

impl Workspace {
    pub fn new(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            cache: Cache::default(),
            writer: None,
            stop: Arc::new(AtomicBool::new(false)),
        })
    }

    /// Ends every later reduction, and the run in progress at its next step, once `stop`
    /// is set: they fail with [`INTERRUPTED`] and leave no cache entry.
    pub fn with_stop(mut self, stop: Arc<AtomicBool>) -> Self {
        self.stop = stop;
        self
    }

    fn check_stop(&self) -> Result<()> {
        if self.stop.load(Ordering::Relaxed) {
            return Err(INTERRUPTED.into());
        }
        Ok(())
    }

    /// Runs whose job names a series folder write it with `writer`.
    pub fn with_writer(mut self, writer: Box<dyn RowWriter>) -> Self {
        self.writer = Some(writer);
        self
    }

    /// A modal body reduced from `body` (a BODY.toml text, paths absolute), written to
    /// `NAME.body.toml` and `NAME.modal`, or read back when neither the body file nor
    /// `inputs` (the model and mesh bytes) changed.
    pub fn reduce(
        &mut self,
        name: &str,
        body: &str,
        inputs: &[u8],
        stage: &str,
    ) -> Result<modes::ModalBody> {
        let stage_err = |e: &dyn std::fmt::Display| format!("stage \"{stage}\": {e}");
        let path = self.dir.join(format!("{name}.body.toml"));
        let modal = self.dir.join(format!("{name}.modal"));
        let meta = self.dir.join(format!("{name}.modal.key"));
        let key = hash(&[body.as_bytes(), inputs]);
        let outputs = [modal.clone()];
        if valid(&meta, key, &outputs) {
            // The codec checks the magic, version and checksum too.
            if let Ok(b) = modes::modal_file::codec::read(&modal) {
                self.cache.hits += 1;
                return Ok(b);
            }
        }
        self.cache.misses += 1;
        std::fs::remove_file(&meta).ok();
        self.check_stop()?;
        write_text(&path, body)?;
        let spec = modes::BodySpec::from_file(&path).map_err(|e| stage_err(&e))?;
        let r = modes::reduce(&spec).map_err(|e| stage_err(&e))?;
        modes::modal_file::codec::write(&modal, &r.body).map_err(|e| stage_err(&e))?;
        record(&meta, key, &outputs)?;
        Ok(r.body)
    }

    fn entry(&self, job: &Job) -> Result<RunEntry> {
        let rd = self.dir.join("runs").join(&job.name);
        std::fs::create_dir_all(&rd)?;
        let dep_bytes: Vec<Vec<u8>> = job
            .deps
            .iter()
            .map(|d| std::fs::read(d).unwrap_or_default())
            .collect();
        let flag: &[u8] = if job.series.is_some() { b"vtk" } else { b"" };
        let mut parts: Vec<&[u8]> = vec![job.text.as_bytes(), flag];
        parts.extend(dep_bytes.iter().map(|b| b.as_slice()));
        let mut outputs: Vec<PathBuf> = vec![rd.join("results.csv"), rd.join("summary.json")];
        if let (Some(d), Some(w)) = (&job.series, &self.writer) {
            outputs.extend(w.outputs(d));
        }
        Ok(RunEntry {
            key: hash(&parts),
            meta: rd.join("cache.key"),
            dir: rd,
            outputs,
        })
    }

    /// The cached run if its key and every output's hash still match and it reads back;
    /// otherwise counts a miss and drops the stale key file.
    fn cached(entry: &RunEntry, cache: &mut Cache) -> Option<Run> {
        if valid(&entry.meta, entry.key, &entry.outputs) {
            if let Ok(run) = crate::run::read(&entry.dir) {
                cache.hits += 1;
                return Some(run);
            }
        }
        cache.misses += 1;
        std::fs::remove_file(&entry.meta).ok();
        None
    }

    /// The scene of `job` built, its modal paths relative to the workspace; errors name
    /// `NAME.scene.toml` there.
    fn build(
        &self,
        job: &Job,
        stage: &str,
    ) -> Result<(
        mbd::scene::Scene,
        mbd::model::Model,
        mbd::scene::InitialState,
    )> {
        let ctx = |e: &dyn std::fmt::Display| format!("stage \"{stage}\", run {}: {e}", job.name);
        let path = self.dir.join(format!("{}.scene.toml", job.name));
        let scene = job.scene.clone().base_dir(&self.dir);
        let (model, init) = scene
            .build(&path.display().to_string())
            .map_err(|e| ctx(&e))?;
        Ok((scene, model, init))
    }

    /// Runs `job` into `runs/NAME/` (its scene.toml, results.csv, summary.json), or reads
    /// it back from the cache when neither the scene nor its modal files changed.
    pub fn run_scene(&mut self, job: &Job, stage: &str) -> Result<Run> {
        let mut cache = self.cache;
        let r = self.run_cached(job, stage, &mut cache);
        self.cache = cache;
        r
    }

    fn run_cached(&self, job: &Job, stage: &str, cache: &mut Cache) -> Result<Run> {
        let entry = self.entry(job)?;
        if let Some(run) = Self::cached(&entry, cache) {
            return Ok(run);
        }
        self.check_stop()?;
        write_text(&entry.dir.join("scene.toml"), &job.text)?;
        let ctx = |e: &dyn std::fmt::Display| format!("stage \"{stage}\", run {}: {e}", job.name);
        let (scene, model, init) = self.build(job, stage)?;
        let settings = mbd::simulate::Settings::from_spec(&scene.simulation);
        let cols = mbd::simulate::columns(&model);
        let mut sink = match (&job.series, &self.writer) {
            (Some(d), Some(w)) => w.open(&model, &cols, d)?,
            _ => None,
        };
        let mut rows = Vec::new();
        let mut sink_err = None;
        let stop = || self.stop.load(Ordering::Relaxed);
        let on_row = &mut |r: &[f64]| {
            if let Some(s) = sink.as_mut() {
                // Every tenth output row: enough to animate, a fraction of the bytes.
                if rows.len() % 10 == 0 {
                    if let Err(e) = s.row(&model, r) {
                        sink_err.get_or_insert(e.to_string());
                    }
                }
            }
            rows.push(r.to_vec());
            Ok(())
        };
        let summary = mbd::simulate::run_until(&model, &init, &settings, on_row, &stop)
            .map_err(|e| ctx(&e))?;
        if summary.stopped_at.is_some() {
            return Err(INTERRUPTED.into());
        }
        if let Some(e) = sink_err {
            return Err(ctx(&e).into());
        }
        if let Some(s) = sink.as_mut() {
            s.finish()?;
        }
        let run = Run {
            columns: cols,
            rows,
            summary,
        };
        crate::run::write(&run, &entry.dir)?;
        record(&entry.meta, entry.key, &entry.outputs)?;
        Ok(run)
    }

    /// [`Workspace::run_scene`] for a job whose scene the run `source` of this workspace
    /// (same text and modal files) has already simulated: its results are copied under
    /// the job's name and the row writer fed from its rows, instead of simulating again.
    /// Cached and checked like a run.
    pub fn reuse_run(&mut self, source: &str, job: &Job, stage: &str) -> Result<Run> {
        let src = self.dir.join("runs").join(source);
        let same = std::fs::read_to_string(src.join("scene.toml")).is_ok_and(|t| t == job.text);
        let Ok(run) =
            crate::run::read(&src).and_then(|r| if same { Ok(r) } else { Err("".into()) })
        else {
            return self.run_scene(job, stage);
        };
        let entry = self.entry(job)?;
        if let Some(run) = Self::cached(&entry, &mut self.cache) {
            return Ok(run);
        }
        write_text(&entry.dir.join("scene.toml"), &job.text)?;
        for f in ["results.csv", "summary.json"] {
            let bytes = std::fs::read(src.join(f))?;
            let tmp = entry.dir.join(format!("{f}.tmp"));
            std::fs::write(&tmp, bytes)?;
            std::fs::rename(&tmp, entry.dir.join(f))?;
        }
        if let (Some(d), Some(w)) = (&job.series, &self.writer) {
            let (_, model, _) = self.build(job, stage)?;
            if let Some(mut sink) = w.open(&model, &run.columns, d)? {
                // Every tenth output row, as a streamed run writes it.
                for row in run.rows.iter().step_by(10) {
                    sink.row(&model, row)?;
                }
                sink.finish()?;
            }
        }
        record(&entry.meta, entry.key, &entry.outputs)?;
        Ok(run)
    }

    /// Runs independent jobs on the machine's cores (each simulation is sequential) and
    /// returns their runs in the jobs' order; the first failure, by job order, is the error.
    pub fn run_jobs(&mut self, jobs: &[Job], stage: &str) -> Result<Vec<Run>> {
        use rayon::prelude::*;
        let this = &*self;
        let results: Vec<(std::result::Result<Run, String>, Cache)> = jobs
            .par_iter()
            .with_max_len(1)
            .map(|j| {
                let mut c = Cache::default();
                let r = this.run_cached(j, stage, &mut c).map_err(|e| e.to_string());
                (r, c)
            })
            .collect();
        let mut runs = Vec::new();
        for (r, c) in results {
            self.cache.hits += c.hits;
            self.cache.misses += c.misses;
            runs.push(r?);
        }
        Ok(runs)
    }
}
