//! Sample consensus: RANSAC (Fischler & Bolles 1981) with adaptive termination, MSAC scoring
//! (Torr & Zisserman 2000), local optimisation by refitting on the inliers (Chum, Matas &
//! Kittler 2003, "LO-RANSAC", simplified to iterated least squares) and PROSAC ordering (Chum &
//! Matas 2005) when the data come sorted by quality.
//!
//! The split follows rust-cv's `sample-consensus` (STYLE.md §3.7): an [`Estimator`] turns a
//! minimal sample into zero or more models (a 7-point fundamental gives up to three), a
//! [`Model`] scores one datum by [`Model::residual`], and [`Consensus`] owns the injected seeded
//! RNG and the scratch buffers and is reused call after call (no allocation in steady state
//! beyond the returned inlier list).
//!
//! Termination: after each new best model with inlier ratio `w`, the number of iterations is
//! capped at `⌈log(1 − confidence) / log(1 − w^s)⌉` (`s` = sample size), as OpenCV's
//! `RANSACUpdateNumIters`, and never exceeds `max_iterations`.

use rand::Rng;

use crate::GeomError;

/// A fitted model that can score one datum.
pub trait Model<D> {
    /// The residual of `datum` under this model, in the data's units (pixels for image
    /// correspondences); `f64::INFINITY` when it cannot be evaluated (a point mapped to
    /// infinity). Never NaN.
    fn residual(&self, datum: &D) -> f64;

    /// The squared residual, `f64::INFINITY` where [`Model::residual`] is infinite; never NaN.
    /// [`Consensus`] scores with it, so a model whose residual is a Euclidean norm should
    /// override it to skip the square root (the default squares [`Model::residual`]).
    fn residual_sq(&self, datum: &D) -> f64 {
        let r = self.residual(datum);
        r * r
    }
}

/// A minimal (and optionally non-minimal) solver.
pub trait Estimator<D> {
    /// The model type.
    type Model: Model<D> + Clone;
    /// Data in a minimal sample.
    fn min_samples(&self) -> usize;
    /// Fits models to a minimal sample, pushing every solution into `out` (cleared by the
    /// caller). A degenerate sample pushes nothing.
    fn estimate(&self, sample: &[D], out: &mut Vec<Self::Model>);
    /// Least-squares fit to a larger inlier set, used by local optimisation and the final
    /// polish. `None` when not available or degenerate; the default has none.
    fn refit(&self, inliers: &[D], current: &Self::Model) -> Option<Self::Model> {
        let _ = (inliers, current);
        None
    }
}

/// How hypotheses are scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scoring {
    /// Count of inliers (classic RANSAC).
    InlierCount,
    /// Truncated quadratic loss `Σ min(r², t²)` (MSAC): also ranks the fit of the inliers.
    Msac,
}

/// Parameters of [`Consensus`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacParams {
    /// Inlier threshold on the residual, data units (OpenCV `findHomography`
    /// `ransacReprojThreshold` default: 3 px).
    pub threshold: f64,
    /// Probability that the result is outlier-free, in (0, 1) (OpenCV default 0.995).
    pub confidence: f64,
    /// Iteration cap (OpenCV `findHomography` default `maxIters` = 2000).
    pub max_iterations: usize,
    /// Scoring rule (default MSAC).
    pub scoring: Scoring,
    /// Refit on the inliers of every new best model (default on).
    pub local_optimisation: bool,
    /// Refit rounds in each local optimisation (default 3).
    pub lo_rounds: usize,
}

impl Default for RansacParams {
    fn default() -> Self {
        Self {
            threshold: 3.0,
            confidence: 0.995,
            max_iterations: 2000,
            scoring: Scoring::Msac,
            local_optimisation: true,
            lo_rounds: 3,
        }
    }
}

impl RansacParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`GeomError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), GeomError> {
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return Err(GeomError::InvalidParam {
                field: "threshold",
                reason: format!("{}: expected finite and > 0", self.threshold),
            });
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(GeomError::InvalidParam {
                field: "confidence",
                reason: format!("{}: expected in (0, 1)", self.confidence),
            });
        }
        if self.max_iterations == 0 {
            return Err(GeomError::InvalidParam {
                field: "max_iterations",
                reason: "0: expected >= 1".into(),
            });
        }
        Ok(())
    }
}

/// The outcome of a consensus run.
#[derive(Clone, Debug)]
pub struct ConsensusResult<M> {
    /// The best model (after local optimisation and the final refit).
    pub model: M,
    /// Indices of the inliers of `model`, ascending.
    pub inliers: Vec<usize>,
    /// Hypothesis iterations run.
    pub iterations: usize,
}

/// A RANSAC/MSAC/PROSAC engine owning its RNG and scratch.
#[derive(Debug)]
pub struct Consensus<R: Rng> {
    params: RansacParams,
    rng: R,
    idx: Vec<usize>,
}

/// Number of iterations for `confidence` given inlier ratio `w` and sample size `s`.
#[must_use]
pub fn iterations_needed(confidence: f64, w: f64, s: usize, cap: usize) -> usize {
    if w >= 1.0 {
        return 1;
    }
    let p = w.powi(s as i32);
    if p <= 0.0 {
        return cap;
    }
    let den = (1.0 - p).ln();
    if den >= 0.0 || !den.is_finite() {
        return cap;
    }
    let k = ((1.0 - confidence).ln() / den).ceil();
    if k.is_finite() && k >= 0.0 {
        (k as usize).clamp(1, cap)
    } else {
        cap
    }
}

impl<R: Rng> Consensus<R> {
    /// An engine for `params` drawing samples from `rng` (seed it for reproducible results).
    ///
    /// # Errors
    /// From [`RansacParams::validate`].
    pub fn new(params: RansacParams, rng: R) -> Result<Self, GeomError> {
        params.validate()?;
        Ok(Self {
            params,
            rng,
            idx: Vec::new(),
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> RansacParams {
        self.params
    }

    fn below(&mut self, n: usize) -> usize {
        // Multiply-shift: unbiased enough for n ≪ 2^32 (bias < n / 2^32).
        ((u64::from(self.rng.next_u32()) * n as u64) >> 32) as usize
    }

    /// Draws `s` distinct indices from `0..n` into `self.idx`; when `forced` is given it is one
    /// of them and the others come from `0..n` excluding it.
    fn draw(&mut self, s: usize, n: usize, forced: Option<usize>) {
        self.idx.clear();
        if let Some(f) = forced {
            self.idx.push(f);
        }
        while self.idx.len() < s {
            let i = self.below(n);
            if !self.idx.contains(&i) {
                self.idx.push(i);
            }
        }
    }

    /// Plain RANSAC/MSAC over all data in random order.
    ///
    /// # Errors
    /// [`GeomError::TooFewPoints`] with fewer data than a minimal sample;
    /// [`GeomError::Degenerate`] when no hypothesis has a minimal set of inliers.
    pub fn run<D: Clone, E: Estimator<D>>(
        &mut self,
        est: &E,
        data: &[D],
    ) -> Result<ConsensusResult<E::Model>, GeomError> {
        self.run_inner(est, data, false)
    }

    /// PROSAC: `data` must be sorted by decreasing quality (e.g. ascending descriptor
    /// distance); samples are drawn from a growing prefix, so good hypotheses come early. Falls
    /// back to uniform sampling once the prefix is the whole set.
    ///
    /// # Errors
    /// As [`Self::run`].
    pub fn run_prosac<D: Clone, E: Estimator<D>>(
        &mut self,
        est: &E,
        data: &[D],
    ) -> Result<ConsensusResult<E::Model>, GeomError> {
        self.run_inner(est, data, true)
    }

    fn score<D, M: Model<D>>(&self, m: &M, data: &[D]) -> (f64, usize) {
        self.score_bounded(m, data, f64::INFINITY)
            .unwrap_or((f64::INFINITY, 0))
    }

    /// Scores `m`; `None` as soon as the cost exceeds `bound` (both scores only grow point by
    /// point, so such a model cannot beat one of cost `bound`: skipping the rest changes no
    /// result).
    fn score_bounded<D, M: Model<D>>(&self, m: &M, data: &[D], bound: f64) -> Option<(f64, usize)> {
        let t = self.params.threshold;
        let t2 = t * t;
        let mut n = 0usize;
        match self.params.scoring {
            Scoring::Msac => {
                let mut cost = 0.0;
                for chunk in data.chunks(64) {
                    for d in chunk {
                        let r2 = m.residual_sq(d);
                        if r2 <= t2 {
                            n += 1;
                            cost += r2;
                        } else {
                            cost += t2;
                        }
                    }
                    if cost > bound {
                        return None;
                    }
                }
                Some((cost, n))
            }
            Scoring::InlierCount => {
                let mut out = 0usize;
                for chunk in data.chunks(64) {
                    for d in chunk {
                        if m.residual_sq(d) <= t2 {
                            n += 1;
                        } else {
                            out += 1;
                        }
                    }
                    if out as f64 > bound {
                        return None;
                    }
                }
                Some((out as f64, n))
            }
        }
    }

    fn inliers_of<D, M: Model<D>>(&self, m: &M, data: &[D]) -> Vec<usize> {
        let t2 = self.params.threshold * self.params.threshold;
        data.iter()
            .enumerate()
            .filter(|(_, d)| m.residual_sq(d) <= t2)
            .map(|(i, _)| i)
            .collect()
    }

    fn local_opt<D: Clone, E: Estimator<D>>(
        &self,
        est: &E,
        data: &[D],
        mut best: (E::Model, f64, usize),
    ) -> (E::Model, f64, usize) {
        let mut buf: Vec<D> = Vec::new();
        for _ in 0..self.params.lo_rounds {
            let inl = self.inliers_of(&best.0, data);
            if inl.len() <= est.min_samples() {
                break;
            }
            buf.clear();
            buf.extend(inl.iter().map(|&i| data[i].clone()));
            let Some(m) = est.refit(&buf, &best.0) else {
                break;
            };
            let (c, n) = self.score(&m, data);
            if c < best.1 {
                best = (m, c, n);
            } else {
                break;
            }
        }
        best
    }

    fn run_inner<D: Clone, E: Estimator<D>>(
        &mut self,
        est: &E,
        data: &[D],
        prosac: bool,
    ) -> Result<ConsensusResult<E::Model>, GeomError> {
        let s = est.min_samples();
        let n = data.len();
        if n < s || s == 0 {
            return Err(GeomError::TooFewPoints {
                what: "consensus",
                needed: s.max(1),
                got: n,
            });
        }
        let p = self.params;
        let mut models: Vec<E::Model> = Vec::new();
        let mut sample: Vec<D> = Vec::with_capacity(s);
        let mut best: Option<(E::Model, f64, usize)> = None;
        let mut max_iter = p.max_iterations;
        // PROSAC growth schedule (Chum & Matas 2005, §2.3) with T_N = max_iterations.
        let mut pn = s;
        let mut t_n = {
            let mut t = p.max_iterations as f64;
            for i in 0..s {
                t *= (s - i) as f64 / (n - i) as f64;
            }
            t
        };
        let mut t_n_prime = 1usize;
        let mut it = 0usize;
        while it < max_iter {
            it += 1;
            if prosac && pn < n {
                if it >= t_n_prime && pn < n {
                    pn += 1;
                    let next = t_n * pn as f64 / (pn - s) as f64;
                    t_n_prime += (next - t_n).ceil().max(1.0) as usize;
                    t_n = next;
                }
                if t_n_prime < it {
                    self.draw(s, pn, None);
                } else {
                    // s-1 from the first pn-1, plus the pn-th point.
                    self.draw(s, pn, Some(pn - 1));
                }
            } else {
                self.draw(s, n, None);
            }
            sample.clear();
            sample.extend(self.idx.iter().map(|&i| data[i].clone()));
            models.clear();
            est.estimate(&sample, &mut models);
            for m in models.drain(..) {
                let bound = best.as_ref().map_or(f64::INFINITY, |b| b.1);
                let Some((c, k)) = self.score_bounded(&m, data, bound) else {
                    continue;
                };
                let better = best.as_ref().is_none_or(|b| c < b.1);
                if better && k >= s {
                    let mut cand = (m, c, k);
                    if p.local_optimisation {
                        cand = self.local_opt(est, data, cand);
                    }
                    max_iter = max_iter.min(iterations_needed(
                        p.confidence,
                        cand.2 as f64 / n as f64,
                        s,
                        p.max_iterations,
                    ));
                    best = Some(cand);
                }
            }
        }
        let Some((mut model, mut cost, _)) = best else {
            return Err(GeomError::Degenerate {
                what: "consensus",
                reason: format!(
                    "no hypothesis in {it} iterations had {s} inliers within {} (degenerate or too noisy data)",
                    p.threshold
                ),
            });
        };
        // Final polish: refit on the inliers while the score improves.
        let mut buf: Vec<D> = Vec::new();
        for _ in 0..2 {
            let inl = self.inliers_of(&model, data);
            if inl.len() <= s {
                break;
            }
            buf.clear();
            buf.extend(inl.iter().map(|&i| data[i].clone()));
            match est.refit(&buf, &model) {
                Some(m) => {
                    let (c, _) = self.score(&m, data);
                    if c <= cost {
                        model = m;
                        cost = c;
                    } else {
                        break;
                    }
                }
                None => break,
            }
        }
        let inliers = self.inliers_of(&model, data);
        Ok(ConsensusResult {
            model,
            inliers,
            iterations: it,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D line `a x + b y + c = 0` (unit normal) as the toy model.
    #[derive(Clone, Debug)]
    struct Line([f64; 3]);
    impl Model<[f64; 2]> for Line {
        fn residual(&self, d: &[f64; 2]) -> f64 {
            (self.0[0] * d[0] + self.0[1] * d[1] + self.0[2]).abs()
        }
    }
    struct LineEst;
    impl Estimator<[f64; 2]> for LineEst {
        type Model = Line;
        fn min_samples(&self) -> usize {
            2
        }
        fn estimate(&self, s: &[[f64; 2]], out: &mut Vec<Line>) {
            let (dx, dy) = (s[1][0] - s[0][0], s[1][1] - s[0][1]);
            let n = dx.hypot(dy);
            if n < 1e-12 {
                return;
            }
            let (a, b) = (-dy / n, dx / n);
            out.push(Line([a, b, -(a * s[0][0] + b * s[0][1])]));
        }
        fn refit(&self, pts: &[[f64; 2]], _: &Line) -> Option<Line> {
            // Total least squares: normal = smallest eigenvector of the scatter matrix.
            let n = pts.len() as f64;
            let (mx, my) = pts
                .iter()
                .fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
            let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
            for p in pts {
                let (x, y) = (p[0] - mx, p[1] - my);
                sxx += x * x;
                sxy += x * y;
                syy += y * y;
            }
            let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
            let (a, b) = (-theta.sin(), theta.cos());
            Some(Line([a, b, -(a * mx + b * my)]))
        }
    }

    fn noisy_line(seed: u64, outlier_frac: f64) -> (Vec<[f64; 2]>, Vec<bool>) {
        use rand::RngExt;
        let mut rng = stereotype_testkit::rng(seed);
        let mut pts = Vec::new();
        let mut truth = Vec::new();
        for i in 0..300 {
            let out = (i as f64 / 300.0) < outlier_frac;
            let x: f64 = rng.random_range(0.0..100.0);
            if out {
                pts.push([x, rng.random_range(0.0..100.0)]);
            } else {
                // y = 0.5 x + 10 with ±0.3 noise.
                pts.push([x, 0.5 * x + 10.0 + rng.random_range(-0.3..0.3)]);
            }
            truth.push(!out);
        }
        (pts, truth)
    }

    /// 60 % outliers: the line is found (slope within 0.01, every true inlier within the
    /// 1-unit threshold is kept) and adaptive termination stops far below the cap.
    #[test]
    fn finds_line_among_outliers_and_stops_early() -> Result<(), GeomError> {
        for prosac in [false, true] {
            let (pts, truth) = noisy_line(1, 0.6);
            let mut c = Consensus::new(
                RansacParams {
                    threshold: 1.0,
                    ..Default::default()
                },
                stereotype_testkit::rng(2),
            )?;
            let r = if prosac {
                // Sort "by quality": true inliers first, as a good descriptor distance would.
                let mut order: Vec<usize> = (0..pts.len()).collect();
                order.sort_by_key(|&i| !truth[i]);
                let sorted: Vec<_> = order.iter().map(|&i| pts[i]).collect();
                c.run_prosac(&LineEst, &sorted)?
            } else {
                c.run(&LineEst, &pts)?
            };
            let l = r.model.0;
            assert!((-l[0] / l[1] - 0.5).abs() < 0.01, "{l:?}");
            assert!(r.inliers.len() >= 120, "{}", r.inliers.len());
            assert!(r.iterations < 200, "{} iterations", r.iterations);
        }
        Ok(())
    }

    #[test]
    fn too_few_or_degenerate_data_give_reasons() -> Result<(), GeomError> {
        let mut c = Consensus::new(RansacParams::default(), stereotype_testkit::rng(3))?;
        assert!(matches!(
            c.run(&LineEst, &[[0.0, 0.0]]),
            Err(GeomError::TooFewPoints { .. })
        ));
        // All points identical: every sample is degenerate.
        let same = vec![[1.0, 1.0]; 10];
        assert!(matches!(
            c.run(&LineEst, &same),
            Err(GeomError::Degenerate { .. })
        ));
        assert!(
            Consensus::new(
                RansacParams {
                    confidence: 1.0,
                    ..Default::default()
                },
                stereotype_testkit::rng(0)
            )
            .is_err()
        );
        Ok(())
    }

    #[test]
    fn iteration_formula_matches_opencv() {
        // OpenCV RANSACUpdateNumIters(p=0.995, ep=0.5, s=4) = ceil(log(0.005)/log(1-0.0625)) = 83.
        assert_eq!(iterations_needed(0.995, 0.5, 4, 2000), 83);
        assert_eq!(iterations_needed(0.995, 0.0, 4, 2000), 2000);
        assert_eq!(iterations_needed(0.995, 1.0, 4, 2000), 1);
    }
}
