//! A second structure through the same procedure as the satellite: a hinged antenna boom
//! (an aluminium plate 1.0 m x 0.4 m x 5 mm on two coaxial hinges) deploying 90 degrees
//! from a free-floating hub under its hinge springs, latching at the design angle. Every
//! step of Fig. 2 runs: the rigid run shows the redundant hinge pair, the normal-modes
//! run ranks its reaction, the Table-1 cases get static modes, the convergence test
//! picks a set, the final run reuses it.

use mbd::scene::{BodySpec, EffectsSpec, ForceSpec, JointSpec, LatchSpec, Scene, SimulationSpec};
use procedure::steps::Observer;
use procedure::*;
use std::path::Path;

const PLATE: &str = r#"units = "SI"
[mesh]
rect = { lx = 1.0, ly = 0.4, nx = 10, ny = 4 }
# Two hinge fittings on the root edge, two nodes each (x = 0 and 0.1 at y = 0.1, 0.3).
[[node_set]]
name = "r1"
box = [[-0.01, 0.05, -1.0], [0.11, 0.15, 1.0]]
[[node_set]]
name = "r2"
box = [[-0.01, 0.25, -1.0], [0.11, 0.35, 1.0]]
[[section]]
elements = "all"
kind = "isotropic"
E = 7.0e10
nu = 0.3
density = 2700.0
thickness = 0.005
"#;

/// The hub (rigid, free) and the boom (flexible), stowed 90 degrees back about the hinge
/// axis (world y): FE x points up (world z) stowed and along world x deployed.
struct Boom {
    end_time: f64,
}

impl Scenes for Boom {
    fn scene(&self, _case: Case, f: &FlexUse) -> Scene {
        let mut sim = SimulationSpec::new(self.end_time, 0.01);
        sim = match f.implicit {
            Some(i) => sim
                .integrator("sdirk2")
                .adaptive(true)
                .tolerances(i.rtol, i.atol)
                .max_step(i.max_step),
            None => sim.tolerances(1e-6, 1e-8).max_step(0.01),
        };
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let mut boom =
            BodySpec::flexible("boom", &f.modal, [0.0; 3]).orientation([h, 0.0, -h, 0.0]);
        boom.modes = Some(f.modes.clone());
        let mut s = Scene::new(sim)
            .effects(EffectsSpec::default().flexibility(f.flexible))
            .body(BodySpec::rigid(
                "hub",
                20.0,
                [1.0, 1.0, 1.0],
                [-0.3, 0.2, 0.0],
            ))
            .body(boom);
        for h in 0..2 {
            let x = f.body.interface(&format!("R{}", h + 1)).unwrap().position;
            // Stowed: the FE point (x, y, z) is at world (-z, y, x).
            s = s
                .joint(
                    JointSpec::new(format!("h{h}"), "revolute", "hub", "boom")
                        .point([-x[2], x[1], x[0]])
                        .axis([0.0, 1.0, 0.0])
                        .interface2(format!("R{}", h + 1)),
                )
                .force(
                    ForceSpec::rsda(format!("h{h}"), 0.0, 0.05)
                        .name(format!("spring_h{h}"))
                        .torque_table([[0.0, 2.0], [90.0, 1.0], [120.0, 1.0]]),
                );
        }
        s.latch(LatchSpec::spring("h0", 90.0, 1e3, 5.0))
    }
}

fn boom(model_file: &Path) -> Procedure {
    Procedure {
        flexible: FlexibleModel {
            name: "boom".into(),
            model_file: model_file.to_path_buf(),
            interfaces: (1..=2)
                .map(|k| Interface {
                    name: format!("R{k}"),
                    nodes: format!("r{k}"),
                    spider: "rigid".into(),
                })
                .collect(),
            edges: vec![Edge {
                name: "root".into(),
                interfaces: ["R1".into(), "R2".into()],
            }],
            normal_modes: 4,
            stress: None,
        },
        ranked: vec![ReactionGroup {
            joints: "h0+h1".into(),
            body: "boom".into(),
        }],
        monitor: Monitor {
            joint: "h0".into(),
            group: "h0+h1".into(),
            body: "boom".into(),
            yaw_body: "hub".into(),
        },
        primary: "deploy".into(),
        latches: 1,
        latch_hint: "check the hinge springs' torque_table".into(),
        end_time: 1.5,
        thresholds: Thresholds {
            static_threshold: 0.1,
            convergence_modes: vec![2],
            convergence_tolerance: 0.05,
            convergence_criterion: procedure::Criterion::Max,
            convergence_window: 0.2,
            frequency_cutoff: 200.0,
            implicit: Implicit {
                rtol: 1e-4,
                atol: 1e-5,
                max_step: 0.01,
                integrator: procedure::ImplicitMethod::DEFAULT,
            },
        },
        final_cases: vec![],
    }
}

struct Quiet;
impl Observer for Quiet {}

#[test]
fn a_hinged_boom_goes_through_the_papers_procedure() {
    let dir = std::env::temp_dir().join(format!("flexmb-procedure-boom-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("boom.model.toml");
    std::fs::write(&model, PLATE).unwrap();
    let p = boom(&model);
    let mut ws = Workspace::new(&dir.join("out")).unwrap();
    let report = steps::run(
        &mut ws,
        &p,
        &Boom {
            end_time: p.end_time,
        },
        4,
        None,
        &mut Quiet,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "peaks {:?}\nchosen {:?}, static modes kept {} (max {:.0} Hz)\nconvergence {:?}\nlatch {:?}",
        report.ranking.peaks,
        report.selection.chosen,
        report.static_body.kept,
        report.static_body.max_hz,
        report.convergence.rows,
        report.finals.primary.summary.events
    );
    // The coaxial pair is redundant on rigid bodies: 2 x 5 equations of rank 5.
    assert_eq!(
        report.rigid.redundancy.equations.len(),
        5,
        "{:?}",
        report.rigid.redundancy
    );
    assert_eq!(report.ranking.peaks.len(), 1);
    // The boom swings about its hinge line: its span and normal forces are the large ones.
    assert!(!report.selection.chosen.is_empty());
    assert_eq!(
        report.selection.cases.len(),
        2 * report.selection.chosen.len()
    );
    assert!(report.static_body.kept > 0);
    let counts: Vec<usize> = report.convergence.rows.iter().map(|r| r.normal).collect();
    assert_eq!(counts, vec![2, 4]);
    assert!(counts.contains(&report.convergence.picked));
    assert_eq!(report.finals.primary.summary.events.len(), 1);
    // The reference against itself.
    let last = report.convergence.rows.last().unwrap();
    assert_eq!((last.reaction_error, last.yaw_error), (0.0, 0.0));
    // A second run is served by the cache.
    let before = ws.cache;
    steps::run(
        &mut ws,
        &p,
        &Boom {
            end_time: p.end_time,
        },
        4,
        None,
        &mut Quiet,
    )
    .unwrap();
    assert_eq!(ws.cache.misses, before.misses, "everything reused");
    std::fs::remove_dir_all(&dir).ok();
}
