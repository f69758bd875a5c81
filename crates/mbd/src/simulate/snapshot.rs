//! A run's state at a given time, for what starts from it rather than records a run:
//! the linearisation (the `linearize` module, which calls it).

use super::{normalize_quaternions, Driver, Settings};
use crate::scene::InitialState;
use crate::state::State;
use crate::{model::Model, Result};

/// The state of a run at time `t`: its constraint rows in use (the rank check's, the
/// latches engaged) and its ODE vector. At `t = 0` the checked initial state; later the
/// run integrated to `t` with `settings`, events and rank checks as in [`super::run`].
pub fn state_at(
    model: &Model,
    init: &InitialState,
    settings: &Settings,
    t: f64,
) -> Result<(State, Vec<f64>)> {
    let mut s = settings.clone();
    s.end_time = t.max(0.0);
    if t > 0.0 {
        s.output_step = s.output_step.min(t);
    }
    let mut run = Driver::new(model, init, &s)?;
    run.record(0.0);
    while t > 0.0 && run.t < t * (1.0 - 1e-14) {
        let (t1, event) = run.step()?;
        run.outputs(event.map_or(t1, |e| e.0), &mut |_| Ok(()))?;
        match event {
            Some((te, _)) => run.fire(te, t1),
            None => run.t = t1,
        }
        normalize_quaternions(model, &mut run.y, &run.ws);
        run.after_step();
    }
    Ok((run.state, run.y))
}
