//! The simulation driver, one stage after another per step: integrate (the integrator's
//! step), locate latch events on its dense output and engage them ([`events`]), sample
//! the events' loads, record the output rows ([`recorder`]), re-check the constraint rank,
//! project if asked. What a run reports is in [`summary`].

mod consistency;
mod events;
mod projection;
mod recorder;
mod snapshot;
pub mod stability;
mod step_stress;
mod summary;
mod system;
mod trajectory;

pub use crate::reactions::{reaction, reaction_for};
pub use recorder::{columns, group_name};
pub use snapshot::state_at;
pub use summary::{Event, StressPeak, Summary, PEAK_SAMPLES};
pub use trajectory::{read_csv, write_csv_header, write_csv_row, Trajectory};

use crate::dae;
use crate::data::Workspace;
use crate::integrate::{
    dopri5::Dopri5,
    sdirk::{Sdirk, ESDIRK4, SDIRK2},
    Stats, Step, StepError, System,
};
use crate::joint::joint_angle;
use crate::model::Model;
use crate::reactions::{joint_frame, Indeterminacy};
use crate::scene::InitialState;
use crate::state::State;
use crate::{MbdError, Result};
use events::Watch;
use nalgebra::{Matrix3, Vector4};
use recorder::Recorder;
use std::time::Instant;
use system::Sys;

/// A failed step whose active constraint rows are independent by less than this (the
/// weakest row's part orthogonal to the others, in the rank test's metric) is reported
/// as a singular configuration, not as stiffness.
const SINGULAR_CONFIGURATION: f64 = 1e-2;

/// Run settings (from the scene's `[simulation]`).
#[derive(Clone, Debug)]
pub struct Settings {
    pub end_time: f64,
    pub output_step: f64,
    pub integrator: String,
    pub rtol: f64,
    pub atol: f64,
    pub max_step: f64,
    pub projection: bool,
    /// sdirk2, esdirk4: error-controlled step instead of the fixed `max_step`.
    pub adaptive: bool,
    /// sdirk2, esdirk4: the Jacobian by the constraint solve's structure
    /// ([`crate::jacobian`]) instead of differences of the whole derivative.
    pub structured_jacobian: bool,
    /// The structured Jacobian takes a flexible body's modal columns through its
    /// interfaces where that is cheaper (`jacobian = "structured"`; false with
    /// `"structured-coordinates"`).
    pub interface_reduction: bool,
}

impl Settings {
    /// The run settings of a scene's `[simulation]` table.
    pub fn from_spec(s: &crate::scene::SimulationSpec) -> Self {
        Self {
            end_time: s.end_time,
            output_step: s.output_step,
            integrator: s.integrator.clone(),
            rtol: s.rtol,
            atol: s.atol,
            max_step: s.max_step.unwrap_or(s.output_step),
            projection: s.projection,
            adaptive: s.adaptive,
            structured_jacobian: s.jacobian != "differences",
            interface_reduction: s.jacobian == "structured",
        }
    }
}

// One per run, never in a collection: the size difference of the variants costs nothing.
#[allow(clippy::large_enum_variant)]
enum Integrator {
    Dopri(Dopri5),
    Sdirk(Sdirk),
}

impl Integrator {
    fn step(
        &mut self,
        sys: &mut dyn System,
        t: f64,
        y: &mut [f64],
        t_end: f64,
    ) -> std::result::Result<(), StepError> {
        match self {
            Self::Dopri(d) => d.step(sys, t, y, t_end),
            Self::Sdirk(s) => s.step(sys, t, y, t_end),
        }
    }
    fn dense(&self) -> &dyn Step {
        match self {
            Self::Dopri(d) => d,
            Self::Sdirk(s) => s,
        }
    }
    fn reset(&mut self) {
        match self {
            Self::Dopri(d) => d.reset(),
            Self::Sdirk(s) => s.reset(),
        }
    }
    fn stats(&self) -> Stats {
        match self {
            Self::Dopri(d) => d.stats,
            Self::Sdirk(s) => s.stats,
        }
    }
}

/// The initial ODE vector.
pub fn initial_vector(model: &Model, init: &InitialState, ws: &Workspace) -> Vec<f64> {
    let l = ws.layout;
    let mut y = vec![0.0; l.len()];
    for b in 0..model.bodies.len() {
        for k in 0..3 {
            y[l.r(b) + k] = init.r[b][k];
            y[l.v(b) + k] = init.v[b][k];
            y[l.w(b) + k] = init.w_b[b][k];
        }
        for k in 0..4 {
            y[l.p(b) + k] = init.p[b][k];
        }
    }
    for (f, fb) in model.flexible.iter().enumerate() {
        let (e, ed, n) = (l.eta(fb), l.eta_dot(fb), fb.modes());
        y[e..e + n].copy_from_slice(&init.eta[f]);
        y[ed..ed + n].copy_from_slice(&init.eta_dot[f]);
    }
    y
}

fn normalize_quaternions(model: &Model, y: &mut [f64], ws: &Workspace) {
    for b in 0..model.bodies.len() {
        let i = ws.layout.p(b);
        let n = Vector4::new(y[i], y[i + 1], y[i + 2], y[i + 3]).norm();
        for k in 0..4 {
            y[i + k] /= n;
        }
    }
}

/// The independent rows at t = 0 and what the dependent ones leave undetermined.
struct Start {
    independent: Vec<usize>,
    redundant: Vec<String>,
    indeterminacy: Indeterminacy,
}

/// Checks that every flexible body's mass matrix is positive definite in its initial
/// deformation, that the initial positions assemble every joint (1e-6 of the scene's
/// size), chooses the independent rows, and checks that the dependent ones and the
/// kinematic locks do not contradict the drivers ([`consistency`]).
fn start(
    model: &Model,
    st: &State,
    init: &InitialState,
    ws: &mut Workspace,
    y: &[f64],
) -> Result<Start> {
    if !dae::update_flexible_mass(model, y, ws) {
        let (fb, _) = model
            .flexible
            .iter()
            .zip(&ws.flex)
            .find(|(_, w)| !w.ok)
            .expect("a body failed");
        return Err(MbdError::Input {
            context: format!("body \"{}\" modal_coordinates", fb.name),
            message: fb.indefinite_mass_reason(ws.layout.modal(y, fb).0),
        });
    }
    dae::constraints(model, st, 0.0, y, ws);
    let scale = init.r.iter().map(|r| r.norm()).fold(1.0, f64::max);
    for j in &model.joints {
        for r in j.row0..j.row0 + j.rows() {
            if ws.phi[r].abs() > 1e-6 * scale {
                return Err(MbdError::Input {
                    context: format!("joint \"{}\"", j.name),
                    message: format!("the initial positions violate the joint by {:.3e} (equation {}); place the bodies so that the joint is assembled", ws.phi[r], r - j.row0),
                });
            }
        }
    }
    let all: Vec<usize> = (0..model.rows).collect();
    let (independent, dependent) = dae::independent_rows(model, ws, &all);
    consistency::check_dependent_rows(model, st, ws, y, &independent, &dependent)?;
    consistency::check_kinematic_latches(model, st, ws, y, &independent)?;
    dae::constraints(model, st, 0.0, y, ws);
    let redundant = dependent
        .iter()
        .map(|&r| {
            let j = &model.joints[crate::reactions::row_owner(model, r).expect("a joint row")];
            format!("{} equation {}", j.name, r - j.row0)
        })
        .collect();
    let indeterminacy = Indeterminacy::new(model, st, ws, y, &independent, &dependent);
    Ok(Start {
        independent,
        redundant,
        indeterminacy,
    })
}

/// Every joint's frame `R_WJ` at y.
fn frames(model: &Model, y: &[f64], ws: &Workspace) -> Vec<Matrix3<f64>> {
    (0..model.joints.len())
        .map(|jn| joint_frame(model, jn, y, ws))
        .collect()
}

/// The run's integrator; DOPRI5's step is bounded by the scene's elastic frequencies
/// (`limit`, [`stability`]).
fn integrator(
    settings: &Settings,
    ws: &Workspace,
    n: usize,
    limit: Option<&stability::StepLimit>,
) -> Integrator {
    match settings.integrator.as_str() {
        name @ ("sdirk2" | "esdirk4") => Integrator::Sdirk(Sdirk::new(
            if name == "sdirk2" { &SDIRK2 } else { &ESDIRK4 },
            n,
            settings.max_step,
            settings.rtol,
            settings.atol,
            settings.adaptive,
            Sys::second_order_of(ws),
        )),
        _ => Integrator::Dopri(Dopri5::new(
            n,
            settings.rtol,
            settings.atol,
            limit.map_or(settings.max_step, |l| settings.max_step.min(l.h)),
        )),
    }
}

/// The run-time rank check (at output steps, outside the step loop): a mechanism passing
/// through a special configuration can gain or lose redundant equations. On a change the
/// mask of indeterminate components is rebuilt; returns whether the rows changed.
fn check_rank(
    model: &Model,
    st: &mut State,
    t: f64,
    y: &[f64],
    ws: &mut Workspace,
    summary: &mut Summary,
    rec: &mut Recorder,
) -> bool {
    dae::constraints(model, st, t, y, ws);
    let mut cand: Vec<usize> = (0..model.rows).collect();
    cand.extend(
        st.active[..st.n_active]
            .iter()
            .copied()
            .filter(|&r| r >= model.rows),
    );
    let (ind, dep) = dae::independent_rows(model, ws, &cand);
    if ind[..] == st.active[..st.n_active] {
        return false;
    }
    st.active[..ind.len()].copy_from_slice(&ind);
    st.n_active = ind.len();
    summary.rank_changes.push((t, dep.len()));
    rec.indeterminacy = Indeterminacy::new(model, st, ws, y, &ind, &dep);
    true
}

/// Counts and per-effect times into the summary at the end of the run.
fn finish(model: &Model, ws: &Workspace, stats: Stats, summary: &mut Summary) {
    summary.steps = stats.steps;
    summary.rejected_steps = stats.rejected_steps;
    summary.evaluations = stats.evaluations;
    summary.jacobians = stats.jacobians;
    summary.factorizations = stats.factorizations;
    summary.dependent_row_solves = ws.dropped_solves;
    if model.gravity.is_some() {
        summary
            .effects_wall_s
            .insert("gravity".into(), ws.effect_time[0]);
    }
    for (e, fe) in model.forces.iter().enumerate() {
        let name = match fe {
            crate::model::ForceElement::Tsda { name, .. }
            | crate::model::ForceElement::Rsda { name, .. }
            | crate::model::ForceElement::Friction { name, .. }
            | crate::model::ForceElement::Cable { name, .. } => name.clone(),
        };
        summary.effects_wall_s.insert(name, ws.effect_time[1 + e]);
    }
    if !model.flexible.is_empty() {
        summary
            .effects_wall_s
            .insert("flexible bodies".into(), ws.effect_time[ws.flex_time]);
    }
    summary
        .effects_wall_s
        .insert("constraints".into(), ws.constraint_time);
}

/// Integrates; `row` receives every output row (the columns of [`columns`]).
pub fn run(
    model: &Model,
    init: &InitialState,
    settings: &Settings,
    row: &mut dyn FnMut(&[f64]) -> Result<()>,
) -> Result<Summary> {
    run_until(model, init, settings, row, &|| false)
}

/// Like [`run`], checking `stop` after every step: when it returns true the run ends at
/// the last output row written, with `completed = false` and `stopped_at` set.
pub fn run_until(
    model: &Model,
    init: &InitialState,
    settings: &Settings,
    row: &mut dyn FnMut(&[f64]) -> Result<()>,
    stop: &dyn Fn() -> bool,
) -> Result<Summary> {
    let wall = Instant::now();
    let mut run = Driver::new(model, init, settings)?;
    run.record(0.0);
    run.summary.energy_initial = run.rec.energy();
    row(&run.rec.out)?;
    let mut stopped = false;
    while run.t < settings.end_time * (1.0 - 1e-14) {
        let (t1, event) = run.step()?;
        run.outputs(event.map_or(t1, |e| e.0), row)?;
        match event {
            Some((te, _)) => run.fire(te, t1),
            None => run.t = t1,
        }
        normalize_quaternions(model, &mut run.y, &run.ws);
        if stop() {
            stopped = true;
            run.summary.stopped_at = Some(run.out_time(run.next_out - 1));
            break;
        }
        run.after_step();
    }
    Ok(run.finish(stopped, wall))
}

/// One run's evolving data: the model's workspace, the ODE vector and its scratch
/// copies, the integrator, the recorder and summary, the watched events, the output clock.
struct Driver<'m> {
    model: &'m Model,
    settings: &'m Settings,
    state: State,
    ws: Workspace,
    y: Vec<f64>,
    yi: Vec<f64>,
    dy: Vec<f64>,
    y_prev: Vec<f64>,
    integ: Integrator,
    /// The implicit integrators' Jacobian by structure (none for dopri5 or
    /// `jacobian = "differences"`).
    jacobian: Option<crate::jacobian::StructuredJacobian>,
    rec: Recorder,
    summary: Summary,
    watch: Vec<Watch>,
    crossings: Vec<(f64, usize)>,
    t: f64,
    next_out: usize,
    checked_out: usize,
    n_out: usize,
}

impl<'m> Driver<'m> {
    /// The initial state, checked and its redundancy analysed; the integrator set up.
    fn new(model: &'m Model, init: &InitialState, settings: &'m Settings) -> Result<Self> {
        let mut ws = Workspace::new(model);
        ws.timing = true;
        let mut state = State::new(model);
        let y = initial_vector(model, init, &ws);
        let start = start(model, &state, init, &mut ws, &y)?;
        let components = start
            .indeterminacy
            .component_names(model, &frames(model, &y, &ws));
        state.active[..start.independent.len()].copy_from_slice(&start.independent);
        state.n_active = start.independent.len();
        for (k, j) in model.joints.iter().enumerate() {
            if j.kind.has_angle() {
                state.angle_ref[k] = joint_angle(model, j, &y, &ws, 0.0).0;
            }
        }
        let n = y.len();
        // Every name but the implicit ones runs DOPRI5 (`integrator`).
        let limit = (!matches!(settings.integrator.as_str(), "sdirk2" | "esdirk4"))
            .then(|| stability::explicit_step_limit(model, &state, 0.0, &y, &mut ws))
            .flatten();
        let integ = integrator(settings, &ws, n, limit.as_ref());
        let jacobian = (matches!(integ, Integrator::Sdirk(_)) && settings.structured_jacobian)
            .then(|| {
                crate::jacobian::StructuredJacobian::with_interface_reduction(
                    model,
                    settings.interface_reduction,
                )
            });
        let mut summary = summary::new_summary(
            model,
            settings,
            &start.redundant,
            &start.indeterminacy.joints,
            components,
        );
        summary.jacobian_colours = jacobian.as_ref().map_or(0, |j| j.colours());
        summary.jacobian_own_evaluations = jacobian
            .as_ref()
            .map_or(0, |j| j.own_evaluations_per_jacobian());
        if let Some(l) = limit.filter(|l| l.h < settings.max_step) {
            summary.explicit_step_limit = l.h;
            summary.explicit_step_limit_source = l.source;
        }
        Ok(Self {
            model,
            settings,
            state,
            ws,
            y,
            yi: vec![0.0; n],
            dy: vec![0.0; n],
            y_prev: vec![0.0; n],
            integ,
            jacobian,
            rec: Recorder::new(model, start.indeterminacy),
            summary,
            watch: Vec::new(),
            crossings: Vec::with_capacity(model.latches.len()),
            t: 0.0,
            next_out: 1,
            checked_out: 0,
            n_out: (settings.end_time / settings.output_step).round() as usize,
        })
    }

    /// The error for a failed step: the evaluation's own reason if it gave one; for a
    /// step that could not be made small enough (or converge), a flexible body's
    /// first-order inertia near its limit (second-order coupling off), or a singular
    /// configuration if the active constraint rows at the last state are nearly
    /// dependent (a driver pushing a mechanism through a dead point), which no integrator
    /// can pass.
    fn explain(&mut self, e: StepError, t_prev: f64) -> MbdError {
        if let Some(why) = &self.ws.failure {
            return MbdError::Integration(format!("{e}: {why}"));
        }
        if let StepError::StepTooSmall(t) | StepError::Newton(t) = e {
            let (model, st) = (self.model, &self.state);
            for fb in &model.flexible {
                let eta = self.ws.layout.modal(&self.y, fb).0;
                if fb.near_first_order_limit(eta) {
                    return MbdError::Integration(format!(
                        "the integration stopped at t = {t}: {}",
                        fb.indefinite_mass_reason(eta)
                    ));
                }
            }
            dae::constraints(model, st, t_prev, &self.y, &mut self.ws);
            let rows = &st.active[..st.n_active];
            if let Some((row, ratio)) = crate::redundancy::weakest_row(model, &self.ws, rows) {
                if ratio < SINGULAR_CONFIGURATION {
                    let j = &model.joints[crate::reactions::row_owner(model, row).expect("a row")];
                    return MbdError::Integration(format!(
                        "the integration stopped at t = {t}: the constraint Jacobian is nearly singular there (equation {} of joint \"{}\" is independent of the other equations by only {ratio:.1e}): the mechanism is at or near a singular configuration, such as a dead point, where no motion satisfies the joints and drivers; a driver cannot push it through",
                        row - j.row0,
                        j.name
                    ));
                }
            }
        }
        MbdError::Integration(e.to_string())
    }

    fn out_time(&self, k: usize) -> f64 {
        (k as f64 * self.settings.output_step).min(self.settings.end_time)
    }

    /// Records the row of the state itself at t.
    fn record(&mut self, t: f64) {
        let (model, ws) = (self.model, &mut self.ws);
        self.rec.record(
            model,
            &self.state,
            (t, &self.y),
            ws,
            &mut self.dy,
            &mut self.summary,
        );
    }

    /// One integrator step, the latch crossings in it (the earliest returned) and the
    /// watched events' loads sampled on it up to the crossing.
    fn step(&mut self) -> Result<(f64, Option<(f64, usize)>)> {
        let (model, t_prev) = (self.model, self.t);
        self.y_prev.copy_from_slice(&self.y);
        let ws = &mut self.ws;
        let stepped = self.integ.step(
            &mut Sys {
                model,
                state: &self.state,
                ws,
                jacobian: self.jacobian.as_mut(),
            },
            t_prev,
            &mut self.y,
            self.settings.end_time,
        );
        if let Err(e) = stepped {
            return Err(self.explain(e, t_prev));
        }
        let t1 = self.integ.dense().t1();
        for fb in &model.flexible {
            let l = self.ws.layout;
            let w = nalgebra::Vector3::from_column_slice(&self.y[l.w(fb.body)..l.w(fb.body) + 3]);
            if let Some(why) = fb.beyond_modal_range(l.modal(&self.y, fb).0, w.norm()) {
                return Err(MbdError::Integration(format!(
                    "the integration stopped at t = {t1}: {why}"
                )));
            }
        }
        let event = events::locate_crossings(
            model,
            &self.state,
            &self.ws,
            self.integ.dense(),
            (t_prev, &self.y_prev),
            (t1, &self.y),
            &mut self.yi,
            &mut self.crossings,
        );
        self.stress_peaks(event.map(|e| e.0), t1);
        events::sample_step(
            model,
            &self.state,
            &mut self.ws,
            self.integ.dense(),
            (t_prev, event.map_or(t1, |e| e.0)),
            &mut self.watch,
            &mut self.yi,
            &mut self.dy,
            &mut self.summary.events,
        );
        Ok((t1, event))
    }

    /// The output rows up to `t_stop`, from the dense output.
    fn outputs(&mut self, t_stop: f64, row: &mut dyn FnMut(&[f64]) -> Result<()>) -> Result<()> {
        while self.next_out <= self.n_out && self.out_time(self.next_out) <= t_stop * (1.0 + 1e-14)
        {
            let to = self.out_time(self.next_out);
            self.integ.dense().interpolate(to, &mut self.yi);
            let (model, ws) = (self.model, &mut self.ws);
            self.rec.record(
                model,
                &self.state,
                (to, &self.yi),
                ws,
                &mut self.dy,
                &mut self.summary,
            );
            if !self.summary.stress_peaks.is_empty() {
                let peaks = recorder::stress_peaks(model, &self.yi, &mut self.ws);
                for (k, (_, p)) in peaks.enumerate() {
                    self.summary.stress_peaks[k].update(&p, to);
                }
            }
            row(&self.rec.out)?;
            self.next_out += 1;
        }
        Ok(())
    }

    /// Restarts at the first crossing `te` of the step ending at t1 and engages every
    /// latch whose crossing lies within the location tolerance of it (symmetric wings lock
    /// together; restarted at te, a latch already a hair past its angle would never see
    /// its crossing again), recording its event and watching its loads for 0.1 s.
    fn fire(&mut self, te: f64, t1: f64) {
        self.integ.dense().interpolate(te, &mut self.y);
        let tol = 4e-13 * t1.max(1.0);
        for i in 0..self.crossings.len() {
            let (tk, k) = self.crossings[i];
            if tk > te + tol {
                continue;
            }
            let (ev, mask) = events::engage(
                self.model,
                &mut self.state,
                &mut self.ws,
                &mut self.y,
                &mut self.dy,
                te,
                k,
            );
            if let Some(mask) = mask {
                self.rec.indeterminacy = mask;
            }
            self.summary.events.push(ev);
            let bodies: Vec<summary::StressPeak> = (self.summary.stress_peaks.iter())
                .map(|p| summary::StressPeak::zero(&p.body))
                .collect();
            self.summary.events.last_mut().unwrap().stress = bodies;
            self.watch.push(Watch {
                event: self.summary.events.len() - 1,
                latch: k,
                until: te + 0.1,
            });
        }
        self.integ.reset();
        self.t = te;
    }

    /// Between steps: the rank check at output steps, the projections if asked, the
    /// joint angles' unwrapping references.
    fn after_step(&mut self) {
        let model = self.model;
        if self.next_out > self.checked_out {
            self.checked_out = self.next_out;
            if check_rank(
                model,
                &mut self.state,
                self.t,
                &self.y,
                &mut self.ws,
                &mut self.summary,
                &mut self.rec,
            ) {
                self.integ.reset();
            }
        }
        if self.settings.projection {
            projection::project_positions(model, &self.state, self.t, &mut self.y, &mut self.ws);
            let _ = projection::project_velocities(
                model,
                &self.state,
                self.t,
                &mut self.y,
                &mut self.ws,
            );
            self.integ.reset();
        }
        for (k, j) in model.joints.iter().enumerate() {
            if j.kind.has_angle() {
                self.state.angle_ref[k] =
                    joint_angle(model, j, &self.y, &self.ws, self.state.angle_ref[k]).0;
            }
        }
    }

    fn finish(mut self, stopped: bool, wall: Instant) -> Summary {
        let model = self.model;
        self.summary.indeterminate_components_final = self
            .rec
            .indeterminacy
            .component_names(model, &frames(model, &self.y, &self.ws));
        self.summary.completed = !stopped;
        self.summary.energy_final = self.rec.energy();
        finish(model, &self.ws, self.integ.stats(), &mut self.summary);
        self.summary.wall_s = wall.elapsed().as_secs_f64();
        self.summary
    }
}
