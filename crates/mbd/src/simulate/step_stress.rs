//! The driver's stress recovery on the integrator's steps (`[outputs] stress`): the run's
//! peaks and those of the latch events still watched.

use super::{recorder, Driver};

impl Driver<'_> {
    /// With `[outputs] stress`, inside a latch event's window (where the transients are
    /// shorter than an output step): the bodies' stress peaks at the step's end, or at
    /// the crossing `te` where the step is cut (the state past it is discarded), into the
    /// run's peaks and those of every event still watched. Outside the windows the
    /// output rows update the run's peaks (`outputs`).
    pub(super) fn stress_peaks(&mut self, te: Option<f64>, t1: f64) {
        if self.summary.stress_peaks.is_empty() || self.watch.is_empty() {
            return;
        }
        let t = te.unwrap_or(t1);
        let y = match te {
            Some(te) => {
                self.integ.dense().interpolate(te, &mut self.yi);
                &self.yi
            }
            None => &self.y,
        };
        let (summary, watch) = (&mut self.summary, &self.watch);
        for (k, (_, p)) in recorder::stress_peaks(self.model, y, &mut self.ws).enumerate() {
            summary.stress_peaks[k].update(&p, t);
            for w in watch.iter().filter(|w| t <= w.until) {
                summary.events[w.event].stress[k].update(&p, t);
            }
        }
    }
}
