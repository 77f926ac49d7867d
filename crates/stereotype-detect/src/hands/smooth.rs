//! One-Euro filter (Casiez, Roussel, Vogel, "1€ Filter: A Simple Speed-based Low-pass Filter
//! for Noisy Input in Interactive Systems", CHI 2012) for landmark trajectories.
//!
//! **Latency.** Each sample goes through an exponential smoother with cutoff
//! `fc = min_cutoff_hz + beta · |ẋ|` (ẋ: the low-passed speed, units/s). For a motion at
//! steady speed v the output trails the input by exactly `τ = 1 / (2π fc)` seconds (the lag of
//! `y ← y + α (x − y)` on a ramp is `(1 − α)/α` samples, and `α = 1 / (1 + τ/T)`). With the
//! defaults (`min_cutoff_hz` 1, `beta` 0.05 per px/s) a hand at rest is smoothed with
//! τ = 159 ms, a finger moving at 200 px/s with τ = 1/(2π · 11) = 14 ms, at 1000 px/s 3 ms.
//! [`OneEuro::lag_s`] returns τ for a given speed; a test checks it on a ramp.

/// Parameters of [`OneEuro`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneEuroParams {
    /// Cutoff at rest (Hz). Lower: less jitter, more lag when still. Casiez et al. suggest
    /// starting at 1 Hz.
    pub min_cutoff_hz: f32,
    /// Cutoff increase per unit of speed (Hz per unit/s). Higher: less lag when moving.
    pub beta: f32,
    /// Cutoff of the speed estimate (Hz); the paper's 1 Hz.
    pub d_cutoff_hz: f32,
}

impl Default for OneEuroParams {
    /// The paper's starting point (1 Hz, d_cutoff 1 Hz) with beta tuned for pixel units.
    fn default() -> Self {
        Self {
            min_cutoff_hz: 1.0,
            beta: 0.05,
            d_cutoff_hz: 1.0,
        }
    }
}

impl OneEuroParams {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`super::HandsError::InvalidParam`] when a cutoff is not positive or `beta` is negative.
    pub fn validate(&self) -> Result<(), super::HandsError> {
        let bad =
            |name: &'static str, v: f32, expected: &'static str| super::HandsError::InvalidParam {
                name,
                got: v.to_string(),
                expected,
            };
        if !(self.min_cutoff_hz > 0.0 && self.min_cutoff_hz.is_finite()) {
            return Err(bad(
                "min_cutoff_hz",
                self.min_cutoff_hz,
                "a positive frequency",
            ));
        }
        if !(self.d_cutoff_hz > 0.0 && self.d_cutoff_hz.is_finite()) {
            return Err(bad("d_cutoff_hz", self.d_cutoff_hz, "a positive frequency"));
        }
        if !(self.beta >= 0.0 && self.beta.is_finite()) {
            return Err(bad("beta", self.beta, ">= 0"));
        }
        Ok(())
    }
}

/// A One-Euro filter for one scalar signal.
#[derive(Clone, Debug)]
pub struct OneEuro {
    params: OneEuroParams,
    state: Option<(f32, f32, f32, f64)>, // (x̂, ẋ̂, last raw x, t)
}

fn alpha(cutoff_hz: f32, dt: f32) -> f32 {
    let tau = 1.0 / (2.0 * std::f32::consts::PI * cutoff_hz);
    1.0 / (1.0 + tau / dt)
}

impl OneEuro {
    /// A filter with validated parameters.
    ///
    /// # Errors
    /// See [`OneEuroParams::validate`].
    pub fn new(params: OneEuroParams) -> Result<Self, super::HandsError> {
        params.validate()?;
        Ok(Self {
            params,
            state: None,
        })
    }

    /// Filters sample `x` taken at time `t_s` (seconds, increasing). The first sample (and a
    /// sample not after the previous one) passes through unchanged.
    pub fn filter(&mut self, x: f32, t_s: f64) -> f32 {
        let Some((prev, dprev, raw_prev, tprev)) = self.state else {
            self.state = Some((x, 0.0, x, t_s));
            return x;
        };
        let dt = (t_s - tprev) as f32;
        if dt <= 0.0 {
            return prev;
        }
        // The speed from the raw samples (as MediaPipe's `OneEuroFilter`), so that it is exact
        // on a ramp and the lag formula holds.
        let dx = (x - raw_prev) / dt;
        let ad = alpha(self.params.d_cutoff_hz, dt);
        let dhat = dprev + ad * (dx - dprev);
        let fc = self.params.min_cutoff_hz + self.params.beta * dhat.abs();
        let y = prev + alpha(fc, dt) * (x - prev);
        self.state = Some((y, dhat, x, t_s));
        y
    }

    /// Forgets the history (the next sample passes through).
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The lag τ = 1 / (2π (min_cutoff + beta·|speed|)) in seconds at a steady `speed`.
    #[must_use]
    pub fn lag_s(&self, speed: f32) -> f32 {
        1.0 / (2.0
            * std::f32::consts::PI
            * (self.params.min_cutoff_hz + self.params.beta * speed.abs()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a ramp at 200 units/s sampled at 100 Hz the steady-state lag equals τ (the module
    /// doc's formula) to 1 %.
    #[test]
    fn ramp_lag_matches_formula() {
        let mut f = OneEuro::new(OneEuroParams::default()).unwrap();
        let (v, dt) = (200.0f32, 0.01f64);
        let mut y = 0.0;
        let mut t = 0.0;
        for i in 0..2000 {
            t = i as f64 * dt;
            y = f.filter(v * t as f32, t);
        }
        let lag = (v * t as f32 - y) / v;
        let want = f.lag_s(v);
        assert!(
            (lag - want).abs() < 0.01 * want,
            "lag {lag} s, formula {want} s"
        );
    }

    #[test]
    fn constant_passes_and_params_are_checked() {
        let mut f = OneEuro::new(OneEuroParams::default()).unwrap();
        for i in 0..10 {
            assert_eq!(f.filter(3.5, f64::from(i) * 0.03), 3.5);
        }
        assert!(
            OneEuro::new(OneEuroParams {
                min_cutoff_hz: 0.0,
                ..Default::default()
            })
            .is_err()
        );
        assert!(
            OneEuro::new(OneEuroParams {
                beta: -1.0,
                ..Default::default()
            })
            .is_err()
        );
    }
}
