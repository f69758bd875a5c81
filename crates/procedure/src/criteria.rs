//! The convergence test's criteria (Fig. 2 step 4): how the response of a mode set is
//! compared with the largest set's.
//!
//! The paper picks its set by eye from the response curves ("the result with two normal
//! modes is very close to the result with 10 normal modes"): the smooth response, not the
//! millisecond transients of the latch impacts, which no small mode set resolves. Three
//! criteria, each a relative error against the reference:
//!
//! - [`Criterion::Max`]: `max_t |a - b| / max_t |b|`, transients included (the strictest);
//! - [`Criterion::Smooth`]: the same on the smooth response: both histories averaged over
//!   a centred window `w` ([`moving_average`]), the samples from `w / 2` before each
//!   latch event to `3 w / 2` after it and those within `w / 2` of the run's ends left
//!   out ([`smooth_diff`]);
//! - [`Criterion::Peak`]: the peaks only, `|max |a| - max |b|| / max |b|` ([`peak_diff`]),
//!   the design loads.

use crate::reactions::{peak, rel_diff};

/// A convergence criterion (`thresholds.convergence_criterion`, docs/procedure-file.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Criterion {
    Max,
    Smooth,
    Peak,
}

impl Criterion {
    pub const ALL: [Criterion; 3] = [Criterion::Max, Criterion::Smooth, Criterion::Peak];

    /// The name in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Max => "max",
            Criterion::Smooth => "smooth",
            Criterion::Peak => "peak",
        }
    }

    /// The criterion named `name` (`max`, `smooth`, `peak`).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The relative error of history `a` against the reference `b` (on times `t`, latch
    /// events at `events`, smoothing window `window` seconds).
    pub fn error(self, t: &[f64], a: &[f64], b: &[f64], events: &[f64], window: f64) -> f64 {
        match self {
            Criterion::Max => rel_diff(a, b),
            Criterion::Smooth => smooth_diff(t, a, b, events, window),
            Criterion::Peak => peak_diff(a, b),
        }
    }
}

/// `|max |a| - max |b|| / max |b|`.
pub fn peak_diff(a: &[f64], b: &[f64]) -> f64 {
    (peak(a) - peak(b)).abs() / peak(b).max(1e-300)
}

/// The centred moving average of `v` over `window` seconds on the uniform times `t`
/// (half-width `round(window / 2 / dt)` samples, shortened at the ends), from prefix
/// sums: O(n).
pub fn moving_average(t: &[f64], v: &[f64], window: f64) -> Vec<f64> {
    let n = v.len().min(t.len());
    if n < 2 {
        return v[..n].to_vec();
    }
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    let half = if dt > 0.0 {
        (window / 2.0 / dt).round() as usize
    } else {
        0
    };
    let mut sum = vec![0.0; n + 1];
    for i in 0..n {
        sum[i + 1] = sum[i] + v[i];
    }
    (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(half), (i + half + 1).min(n));
            (sum[hi] - sum[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// Whether `t` lies in a latch transient: from `w / 2` before an event (the averaging
/// window reaches back that far) to `3 w / 2` after it.
fn in_transient(t: f64, events: &[f64], w: f64) -> bool {
    events.iter().any(|&e| t >= e - w / 2.0 && t <= e + 1.5 * w)
}

/// The relative difference of the smooth responses: `a` and `b` averaged over `window`,
/// the latch transients and the first and last `window / 2` (where the average is
/// incomplete) left out, `max |A - B| / max |B|` over the samples that remain.
pub fn smooth_diff(t: &[f64], a: &[f64], b: &[f64], events: &[f64], window: f64) -> f64 {
    let n = t.len().min(a.len()).min(b.len());
    if n == 0 {
        return 0.0;
    }
    let (sa, sb) = (
        moving_average(&t[..n], &a[..n], window),
        moving_average(&t[..n], &b[..n], window),
    );
    let (first, last) = (t[0] + window / 2.0, t[n - 1] - window / 2.0);
    let kept = |i: &usize| t[*i] >= first && t[*i] <= last && !in_transient(t[*i], events, window);
    let (mut d, mut scale) = (0.0f64, 0.0f64);
    for i in (0..n).filter(kept) {
        if sa[i].is_finite() && sb[i].is_finite() {
            d = d.max((sa[i] - sb[i]).abs());
            scale = scale.max(sb[i].abs());
        }
    }
    d / scale.max(1e-300)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, dt: f64) -> Vec<f64> {
        (0..n).map(|i| 0.1 + i as f64 * dt).collect()
    }

    #[test]
    fn moving_average_is_exact_on_lines_and_kills_a_resolved_sine() {
        // Reference: the mean of a line over a symmetric window is its centre value; the
        // mean of sin(2 pi f t) over a whole number of periods is 0.
        let t = grid(2001, 1e-3);
        let line: Vec<f64> = t.iter().map(|t| 3.0 - 2.5 * t).collect();
        let avg = moving_average(&t, &line, 0.2);
        for i in 100..1900 {
            assert!(
                (avg[i] - line[i]).abs() < 1e-12,
                "{i}: {} {}",
                avg[i],
                line[i]
            );
        }
        // 201 samples at 1 ms span 0.201 s: 2.01 periods of 10 Hz, a residue of
        // 1/201 of the amplitude at most.
        let sine: Vec<f64> = t
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * 10.0 * t).sin())
            .collect();
        let avg = moving_average(&t, &sine, 0.2);
        for a in &avg[100..1900] {
            assert!(a.abs() < 1.0 / 201.0 + 1e-12, "{a}");
        }
    }

    #[test]
    fn smooth_diff_ignores_a_latch_transient_and_vibration_the_max_criterion_sees() {
        // Reference b: a smooth ramp. a: the same ramp, a 10 Hz vibration of 5% of its
        // peak everywhere and a decaying 50% spike after a latch at t = 1.2 s (decay
        // time 0.03 s, gone to e^-10 after 0.3 s). The max criterion sees the spike
        // (about 0.5); the smooth one the vibration's residue and the spike's tail,
        // far below 1% (the window spans 2 periods; the tail 1.5 w = 0.3 s on is e^-10).
        let t = grid(3001, 1e-3);
        let b: Vec<f64> = t.iter().map(|t| 10.0 * t).collect();
        let pk = 10.0 * t[3000];
        let a: Vec<f64> = t
            .iter()
            .zip(&b)
            .map(|(&t, b)| {
                let vib = 0.05 * pk * (2.0 * std::f64::consts::PI * 10.0 * t).sin();
                let spike = if t >= 1.2 {
                    0.5 * pk * (-(t - 1.2) / 0.03).exp()
                } else {
                    0.0
                };
                b + vib + spike
            })
            .collect();
        let max = Criterion::Max.error(&t, &a, &b, &[1.2], 0.2);
        assert!((max - 0.5).abs() < 0.06, "{max}");
        let smooth = Criterion::Smooth.error(&t, &a, &b, &[1.2], 0.2);
        assert!(smooth < 1e-3, "{smooth}");
        // Without the event the averaged spike stays in: 0.5 pk * 0.03 / 0.2 = 7.5%.
        let unmasked = Criterion::Smooth.error(&t, &a, &b, &[], 0.2);
        assert!(unmasked > 0.05, "{unmasked}");
    }

    #[test]
    fn peak_diff_compares_design_loads_only() {
        // Reference: hand values. A shifted copy of a pulse has the same peak (error 0,
        // while the max criterion sees the whole pulse); a 10% larger one, 0.1.
        let t = grid(1000, 1e-3);
        let pulse = |c: f64, h: f64| -> Vec<f64> {
            t.iter()
                .map(|t| h * (-((t - c) / 0.02).powi(2)).exp())
                .collect()
        };
        let b = pulse(0.5, -4.0);
        assert!(peak_diff(&pulse(0.6, -4.0), &b) < 1e-12);
        assert!(Criterion::Max.error(&t, &pulse(0.6, -4.0), &b, &[], 0.1) > 0.9);
        assert!((peak_diff(&pulse(0.5, 4.4), &b) - 0.1).abs() < 1e-12);
        assert_eq!(Criterion::parse("smooth"), Some(Criterion::Smooth));
        assert_eq!(Criterion::parse("rms"), None);
    }
}
