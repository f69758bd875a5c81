//! The procedure file (`PROC.toml`, docs/procedure-file.md): a thin adapter from TOML to
//! the typed [`Procedure`] and a generic [`Scenes`] ([`FileScenes`]) that takes the
//! structure from scene files (SCENE.toml, docs/scene-file.md) whose flexible bodies are
//! named in `[flexible] bodies`. Every table denies unknown keys; every error names the
//! file and the key.

use crate::spec::{
    Case, Edge, FinalCase, FlexUse, FlexibleModel, Implicit, ImplicitMethod, Interface, Monitor,
    Procedure, ReactionGroup, Scenes, Thresholds,
};
use crate::{Criterion, Result};
use mbd::scene::{ModesSpec, Scene};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    #[serde(default)]
    title: Option<String>,
    primary: PrimarySpec,
    flexible: FlexibleSpec,
    #[serde(default)]
    ranked: Vec<RankedSpec>,
    monitor: MonitorSpec,
    #[serde(default)]
    thresholds: ThresholdSpec,
    #[serde(default)]
    final_case: Vec<FinalSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PrimarySpec {
    name: String,
    scene: SceneRef,
    #[serde(default)]
    label: Option<String>,
    end_time: Option<f64>,
    latches: Option<usize>,
    #[serde(default)]
    latch_hint: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InterfaceSpec {
    name: String,
    nodes: String,
    #[serde(default = "default_spider")]
    spider: String,
}

fn default_spider() -> String {
    "rigid".into()
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EdgeSpec {
    name: String,
    interfaces: [String; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FlexibleSpec {
    name: String,
    model: PathBuf,
    bodies: Vec<String>,
    normal_modes: usize,
    interface: Vec<InterfaceSpec>,
    #[serde(default)]
    edge: Vec<EdgeSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RankedSpec {
    joints: String,
    body: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MonitorSpec {
    joint: String,
    group: Option<String>,
    body: String,
    yaw_body: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImplicitSpec {
    #[serde(default = "default_rtol")]
    rtol: f64,
    #[serde(default = "default_atol")]
    atol: f64,
    #[serde(default = "default_max_step")]
    max_step: f64,
    #[serde(default = "default_implicit_integrator")]
    integrator: String,
}

fn default_implicit_integrator() -> String {
    ImplicitMethod::DEFAULT.name().into()
}

fn default_rtol() -> f64 {
    1e-4
}
fn default_atol() -> f64 {
    1e-5
}
fn default_max_step() -> f64 {
    0.01
}

impl Default for ImplicitSpec {
    fn default() -> Self {
        Self {
            rtol: default_rtol(),
            atol: default_atol(),
            max_step: default_max_step(),
            integrator: default_implicit_integrator(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdSpec {
    #[serde(default = "default_static_threshold")]
    static_threshold: f64,
    #[serde(default)]
    convergence_modes: Vec<usize>,
    #[serde(default = "default_convergence_tolerance")]
    convergence_tolerance: f64,
    #[serde(default = "default_convergence_criterion")]
    convergence_criterion: String,
    #[serde(default = "default_convergence_window")]
    convergence_window: f64,
    #[serde(default = "default_cutoff")]
    frequency_cutoff: f64,
    #[serde(default)]
    implicit: ImplicitSpec,
}

fn default_static_threshold() -> f64 {
    0.1
}
fn default_convergence_tolerance() -> f64 {
    0.05
}
fn default_convergence_criterion() -> String {
    "max".into()
}
/// Seconds: two periods of a 10 Hz latch oscillation.
pub const DEFAULT_CONVERGENCE_WINDOW: f64 = 0.2;
fn default_convergence_window() -> f64 {
    DEFAULT_CONVERGENCE_WINDOW
}
fn default_cutoff() -> f64 {
    f64::INFINITY
}

impl Default for ThresholdSpec {
    fn default() -> Self {
        Self {
            static_threshold: default_static_threshold(),
            convergence_modes: Vec::new(),
            convergence_tolerance: default_convergence_tolerance(),
            convergence_criterion: default_convergence_criterion(),
            convergence_window: default_convergence_window(),
            frequency_cutoff: default_cutoff(),
            implicit: ImplicitSpec::default(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FinalSpec {
    name: String,
    label: Option<String>,
    scene: SceneRef,
}

/// A scene file (relative to the procedure file) or the scene itself, inline.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum SceneRef {
    File(PathBuf),
    Inline(toml::Table),
}

/// The structure of a procedure file: the primary scene and one scene per final case,
/// read from their files, and the bodies that use the flexible component's modal file.
#[derive(Clone, Debug)]
pub struct FileScenes {
    /// The primary scene (index 0) and the final cases' scenes, in order.
    pub scenes: Vec<Scene>,
    /// Their files (for the report).
    pub files: Vec<PathBuf>,
    /// The bodies of every scene that use the flexible component.
    pub bodies: Vec<String>,
    /// Simulated time of every run.
    pub end_time: f64,
}

/// A procedure file read: the procedure, its scenes, and its title.
#[derive(Clone, Debug)]
pub struct ProcedureFile {
    pub path: PathBuf,
    pub title: String,
    /// What the primary scene is (the report's name for it).
    pub primary_label: String,
    pub procedure: Procedure,
    pub scenes: FileScenes,
}

/// Reads a procedure file; paths in it are relative to its folder.
pub fn from_file(path: &Path) -> Result<ProcedureFile> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    from_toml(&text, path)
}

/// Parses a procedure file; `path` labels errors and its folder anchors the file's paths.
pub fn from_toml(text: &str, path: &Path) -> Result<ProcedureFile> {
    let file = path.display().to_string();
    let spec: FileSpec =
        toml::from_str(text).map_err(|e| format!("{file}: {}", e.to_string().trim_end()))?;
    let cx = Ctx {
        file: &file,
        dir: path.parent().unwrap_or(Path::new(".")),
        bodies: &spec.flexible.bodies,
    };
    check_flexible(&cx, &spec.flexible)?;
    check_thresholds(&cx, &spec.thresholds, spec.flexible.normal_modes)?;
    let (primary, primary_file) = cx.read_scene("primary.scene", &spec.primary.scene)?;
    check_names(&cx, &spec, &primary)?;
    let end_time = spec.primary.end_time.unwrap_or(primary.simulation.end_time);
    if !(end_time > 0.0) {
        return Err(cx.bad("primary.end_time", "positive".into()));
    }
    let mut scenes = vec![primary];
    let mut files = vec![primary_file];
    let mut final_cases = Vec::new();
    for c in &spec.final_case {
        let (s, p) = cx.read_scene(&format!("final_case \"{}\" scene", c.name), &c.scene)?;
        scenes.push(s);
        files.push(p);
        final_cases.push(FinalCase {
            name: c.name.clone(),
            label: c.label.clone().unwrap_or_else(|| c.name.clone()),
        });
    }
    let latches = spec.primary.latches.unwrap_or(scenes[0].latch.len());
    let latch_hint = spec.primary.latch_hint.clone().unwrap_or_else(|| {
        format!(
            "check the torque tables and latch angles of {}, or give a longer primary.end_time",
            files[0].display()
        )
    });
    let procedure = Procedure {
        flexible: flexible_model(cx.dir, &spec.flexible),
        ranked: spec
            .ranked
            .iter()
            .map(|r| ReactionGroup {
                joints: r.joints.clone(),
                body: r.body.clone(),
            })
            .collect(),
        monitor: monitor(&spec.monitor),
        primary: spec.primary.name.clone(),
        latches,
        latch_hint,
        end_time,
        thresholds: thresholds(&spec.thresholds),
        final_cases,
    };
    Ok(ProcedureFile {
        path: path.to_path_buf(),
        title: spec
            .title
            .clone()
            .unwrap_or_else(|| spec.flexible.name.clone()),
        primary_label: spec
            .primary
            .label
            .clone()
            .unwrap_or_else(|| spec.primary.name.clone()),
        procedure,
        scenes: FileScenes {
            scenes,
            files,
            bodies: spec.flexible.bodies.clone(),
            end_time,
        },
    })
}

/// What the checks of one procedure file share: its name (for errors), its folder (the
/// anchor of its paths) and the scene bodies that are the flexible component.
struct Ctx<'a> {
    file: &'a str,
    dir: &'a Path,
    bodies: &'a [String],
}

impl Ctx<'_> {
    fn bad(&self, key: &str, m: String) -> crate::Error {
        format!("{}: {key}: {m}", self.file).into()
    }

    /// A scene of the file (a path relative to it, or an inline table), each of the
    /// flexible component's bodies in it checked to be a flexible body.
    fn read_scene(&self, key: &str, r: &SceneRef) -> Result<(Scene, PathBuf)> {
        let (s, p) = match r {
            SceneRef::File(rel) => {
                let p = self.dir.join(rel);
                let s = Scene::from_file(&p).map_err(|e| self.bad(key, e.to_string()))?;
                (s, p)
            }
            SceneRef::Inline(t) => {
                let mut s: Scene = toml::Value::Table(t.clone())
                    .try_into()
                    .map_err(|e: toml::de::Error| self.bad(key, e.to_string().trim_end().into()))?;
                s.base_dir = self.dir.to_path_buf();
                (s, PathBuf::from(format!("{}, {key}", self.file)))
            }
        };
        for b in self.bodies {
            match s.body.iter().find(|x| &x.name == b) {
                Some(x) if x.kind == "flexible" => {}
                Some(_) => {
                    return Err(self.bad(
                        "flexible.bodies",
                        format!("body \"{b}\" of {} is not kind = \"flexible\"", p.display()),
                    ))
                }
                None => {
                    return Err(self.bad(
                        "flexible.bodies",
                        format!("no body \"{b}\" in {}", p.display()),
                    ))
                }
            }
        }
        Ok((s, p))
    }
}

/// `[flexible]`: modes, bodies and interfaces given; every edge's interfaces declared.
fn check_flexible(cx: &Ctx, f: &FlexibleSpec) -> Result<()> {
    if f.normal_modes == 0 {
        return Err(cx.bad("flexible.normal_modes", "must be at least 1".into()));
    }
    if f.bodies.is_empty() {
        return Err(cx.bad(
            "flexible.bodies",
            "name at least one body of the scene".into(),
        ));
    }
    if f.interface.is_empty() {
        return Err(cx.bad(
            "flexible.interface",
            "at least one [[flexible.interface]]".into(),
        ));
    }
    for e in &f.edge {
        if let Some(i) = e
            .interfaces
            .iter()
            .find(|i| !f.interface.iter().any(|x| &x.name == *i))
        {
            return Err(cx.bad(
                "flexible.edge.interfaces",
                format!(
                    "edge \"{}\": \"{i}\" is not a [[flexible.interface]] name",
                    e.name
                ),
            ));
        }
    }
    Ok(())
}

/// `[thresholds]`: mode counts within the normal modes, threshold and tolerance in range.
fn check_thresholds(cx: &Ctx, th: &ThresholdSpec, normal_modes: usize) -> Result<()> {
    if let Some(&m) = th
        .convergence_modes
        .iter()
        .find(|&&m| m == 0 || m > normal_modes)
    {
        return Err(cx.bad(
            "thresholds.convergence_modes",
            format!("{m}: mode counts in 1..={normal_modes} (flexible.normal_modes)"),
        ));
    }
    if !(th.static_threshold > 0.0 && th.static_threshold <= 1.0) {
        return Err(cx.bad("thresholds.static_threshold", "in (0, 1]".into()));
    }
    if !(th.convergence_tolerance > 0.0) {
        return Err(cx.bad("thresholds.convergence_tolerance", "positive".into()));
    }
    if ImplicitMethod::parse(&th.implicit.integrator).is_none() {
        return Err(cx.bad(
            "thresholds.implicit.integrator",
            format!(
                "\"esdirk4\" or \"sdirk2\", not \"{}\"",
                th.implicit.integrator
            ),
        ));
    }
    if Criterion::parse(&th.convergence_criterion).is_none() {
        return Err(cx.bad(
            "thresholds.convergence_criterion",
            format!(
                "\"max\", \"smooth\" or \"peak\", not \"{}\"",
                th.convergence_criterion
            ),
        ));
    }
    if !(th.convergence_window > 0.0) {
        return Err(cx.bad("thresholds.convergence_window", "positive seconds".into()));
    }
    Ok(())
}

/// The bodies and joints the monitor and the ranking name exist in the primary scene
/// (a group `J1+J2`: each of its joints).
fn check_names(cx: &Ctx, spec: &FileSpec, primary: &Scene) -> Result<()> {
    for (key, b) in [
        ("monitor.body", &spec.monitor.body),
        ("monitor.yaw_body", &spec.monitor.yaw_body),
    ]
    .into_iter()
    .chain(spec.ranked.iter().map(|r| ("ranked.body", &r.body)))
    {
        if !primary.body.iter().any(|x| &x.name == b) {
            return Err(cx.bad(key, format!("no body \"{b}\" in the primary scene")));
        }
    }
    let joint_exists = |j: &str| {
        j.split('+')
            .all(|n| primary.joint.iter().any(|x| x.name == n))
    };
    for (key, j) in [("monitor.joint", &spec.monitor.joint)]
        .into_iter()
        .chain(spec.ranked.iter().map(|r| ("ranked.joints", &r.joints)))
    {
        if !joint_exists(j) {
            return Err(cx.bad(key, format!("no joint \"{j}\" in the primary scene")));
        }
    }
    Ok(())
}

fn flexible_model(dir: &Path, f: &FlexibleSpec) -> FlexibleModel {
    FlexibleModel {
        name: f.name.clone(),
        model_file: dir.join(&f.model),
        interfaces: f
            .interface
            .iter()
            .map(|i| Interface {
                name: i.name.clone(),
                nodes: i.nodes.clone(),
                spider: i.spider.clone(),
            })
            .collect(),
        edges: f
            .edge
            .iter()
            .map(|e| Edge {
                name: e.name.clone(),
                interfaces: e.interfaces.clone(),
            })
            .collect(),
        normal_modes: f.normal_modes,
        stress: None,
    }
}

fn monitor(m: &MonitorSpec) -> Monitor {
    Monitor {
        joint: m.joint.clone(),
        group: m.group.clone().unwrap_or_else(|| m.joint.clone()),
        body: m.body.clone(),
        yaw_body: m.yaw_body.clone(),
    }
}

fn thresholds(th: &ThresholdSpec) -> Thresholds {
    Thresholds {
        static_threshold: th.static_threshold,
        convergence_modes: th.convergence_modes.clone(),
        convergence_tolerance: th.convergence_tolerance,
        // Checked in `check_thresholds`.
        convergence_criterion: Criterion::parse(&th.convergence_criterion)
            .unwrap_or(Criterion::Max),
        convergence_window: th.convergence_window,
        frequency_cutoff: th.frequency_cutoff,
        implicit: Implicit {
            rtol: th.implicit.rtol,
            atol: th.implicit.atol,
            max_step: th.implicit.max_step,
            // Checked in `check_thresholds`.
            integrator: ImplicitMethod::parse(&th.implicit.integrator)
                .unwrap_or(ImplicitMethod::DEFAULT),
        },
    }
}

impl FileScenes {
    /// The scene of a case with the flexible bodies as `f` says: their modal file and
    /// modes, `[effects] flexibility`, the implicit integrator where `f.implicit` is
    /// set, and `end_time`. Modal paths are relative to the workspace.
    pub fn scene_value(&self, case: Case, f: &FlexUse) -> Scene {
        self.with(case, &f.modal, &f.modes, f.flexible, f.implicit)
    }

    fn with(
        &self,
        case: Case,
        modal: &str,
        modes: &ModesSpec,
        flexible: bool,
        implicit: Option<Implicit>,
    ) -> Scene {
        let k = match case {
            Case::Primary => 0,
            Case::Final(k) => k + 1,
        };
        let mut s = self.scenes[k].clone();
        s.simulation.end_time = self.end_time;
        if let Some(i) = implicit {
            s.simulation.integrator = i.integrator.name().into();
            s.simulation.adaptive = true;
            s.simulation.rtol = i.rtol;
            s.simulation.atol = i.atol;
            s.simulation.max_step = Some(i.max_step);
        }
        s.effects.flexibility = Some(flexible);
        for b in s.body.iter_mut().filter(|b| self.bodies.contains(&b.name)) {
            b.modal = Some(modal.to_string());
            b.modes = Some(modes.clone());
        }
        s
    }
}

impl Scenes for FileScenes {
    fn scene(&self, case: Case, f: &FlexUse) -> Scene {
        self.scene_value(case, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boom() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/boom/boom.procedure.toml")
    }

    #[test]
    fn the_boom_file_reads_and_its_scenes_round_trip() {
        let pf = from_file(&boom()).unwrap_or_else(|e| panic!("{e}"));
        let p = &pf.procedure;
        assert_eq!(p.flexible.normal_modes, 4);
        assert_eq!(p.flexible.interfaces.len(), 2);
        assert_eq!(p.latches, 1);
        assert_eq!(p.end_time, 1.5);
        assert_eq!(p.thresholds.convergence_modes, vec![2]);
        let s = &pf.scenes;
        let v = s.with(
            Case::Primary,
            "boom_s2.modal",
            &ModesSpec::List(vec![1, 2]),
            true,
            Some(p.thresholds.implicit),
        );
        assert_eq!(v.simulation.integrator, "sdirk2");
        let boom = v.body.iter().find(|b| b.name == "boom").unwrap();
        assert_eq!(boom.modes, Some(ModesSpec::List(vec![1, 2])));
        // The text the workspace runs is the same value.
        let text = toml::to_string(&v).unwrap();
        let back = Scene::from_toml(&text, Path::new("x.toml")).unwrap();
        assert_eq!(back, v.base_dir(""));
    }

    #[test]
    fn an_inline_scene_is_the_same_scene() {
        let dir = boom().parent().unwrap().to_path_buf();
        let mut t: toml::Table = std::fs::read_to_string(boom()).unwrap().parse().unwrap();
        let scene: toml::Table = std::fs::read_to_string(dir.join("boom.scene.toml"))
            .unwrap()
            .parse()
            .unwrap();
        t["primary"]
            .as_table_mut()
            .unwrap()
            .insert("scene".into(), toml::Value::Table(scene));
        let inline = from_toml(&toml::to_string(&t).unwrap(), &boom()).unwrap();
        let file = from_file(&boom()).unwrap();
        assert_eq!(inline.scenes.scenes, file.scenes.scenes);
        assert_eq!(inline.procedure, file.procedure);
        // Its errors name the key inside the inline scene.
        let mut bad = t.clone();
        bad["primary"]["scene"]["simulation"]
            .as_table_mut()
            .unwrap()
            .insert("end_tme".into(), toml::Value::Float(1.0));
        let e = from_toml(&toml::to_string(&bad).unwrap(), &boom())
            .unwrap_err()
            .to_string();
        assert!(e.contains("primary.scene") && e.contains("end_tme"), "{e}");
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let text = std::fs::read_to_string(boom()).unwrap();
        let err = |t: &str| from_toml(t, &boom()).unwrap_err().to_string();
        let e = err(&text.replace("yaw_body", "yaw_bod"));
        assert!(
            e.contains("boom.procedure.toml") && e.contains("yaw_bod"),
            "{e}"
        );
        let e = err(&text.replace("bodies = [\"boom\"]", "bodies = [\"hub\"]"));
        assert!(e.contains("flexible.bodies") && e.contains("hub"), "{e}");
        let e = err(&text.replace("convergence_modes = [2]", "convergence_modes = [9]"));
        assert!(e.contains("thresholds.convergence_modes"), "{e}");
        let e = err(&text.replace("joints = \"h0+h1\"", "joints = \"h0+h2\""));
        assert!(e.contains("ranked.joints") && e.contains("h0+h2"), "{e}");
        let with = |extra: &str| {
            text.replace(
                "convergence_modes = [2]",
                &format!("convergence_modes = [2]\n{extra}"),
            )
        };
        let e = err(&with("convergence_criterion = \"rms\""));
        assert!(
            e.contains("thresholds.convergence_criterion") && e.contains("rms"),
            "{e}"
        );
        let e = err(&with("convergence_window = 0.0"));
        assert!(e.contains("thresholds.convergence_window"), "{e}");
        let p = from_toml(
            &with("convergence_criterion = \"smooth\"\nconvergence_window = 0.5"),
            &boom(),
        )
        .unwrap();
        assert_eq!(
            p.procedure.thresholds.convergence_criterion,
            Criterion::Smooth
        );
        assert_eq!(p.procedure.thresholds.convergence_window, 0.5);
        // The implicit method: sdirk2 unless named; a name it does not know is an error.
        let implicit =
            |extra: &str| text.replace("max_step = 0.01", &format!("max_step = 0.01\n{extra}"));
        let e = err(&implicit("integrator = \"radau5\""));
        assert!(
            e.contains("thresholds.implicit.integrator") && e.contains("radau5"),
            "{e}"
        );
        let p = from_toml(&implicit("integrator = \"esdirk4\""), &boom()).unwrap();
        let i = p.procedure.thresholds.implicit;
        assert_eq!(i.integrator, crate::ImplicitMethod::Esdirk4);
        let all = ModesSpec::Named("all".into());
        let scene = p
            .scenes
            .with(Case::Primary, "boom.modal", &all, true, Some(i));
        assert_eq!(scene.simulation.integrator, "esdirk4");
        assert!(scene.simulation.adaptive);
        let p = from_toml(&text, &boom()).unwrap();
        assert_eq!(
            p.procedure.thresholds.implicit.integrator,
            crate::ImplicitMethod::Sdirk2
        );
    }
}
