//! The improved cross-entropy method (iCEM, Pinneri et al. 2020): CEM with coloured noise,
//! elites kept across iterations and control steps, the plan's mean as a candidate and a
//! population that shrinks per iteration.

use std::sync::Arc;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::{
    PlanError, Planner, Standing, centre, check_observation, refit_to_elites, sequence_returns,
    shift_plan, top_k,
};
use crate::model::{Context, DynamicsModel};
use crate::task::Task;

/// iCEM settings (the defaults are the paper's, at this crate's population).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IcemConfig {
    /// Sequences sampled in the first iteration. Default 500.
    pub population: usize,
    /// Planning horizon. Default 10.
    pub horizon: usize,
    /// Refinement iterations per control step. Default 3.
    pub iterations: usize,
    /// Elites per iteration. Default 50.
    pub elites: usize,
    /// Exponent β of the noise's power spectrum `1/f^β` along the horizon: 0 is white noise
    /// (plain CEM's), 2 is Brownian-like; the paper uses 2-2.5. Default 2.0.
    pub noise_beta: f32,
    /// The population shrinks by this factor per iteration (`N_i = max(N γ^{−i}, 2 elites)`).
    /// Default 1.25.
    pub decay: f32,
    /// Fraction of the elites kept: into the next iteration, and (shifted by one step) into the
    /// first iteration of the next control step. In [0, 1]. Default 0.3.
    pub keep_elites: f32,
    /// Weight of the old distribution in the update (`μ ← αμ + (1−α)μ_elite`). Default 0.1.
    pub alpha: f32,
    /// Initial standard deviation, as a fraction of the half-range of the action bounds.
    /// Default 0.5.
    pub init_std: f32,
    /// Reward discount. Default 0.99.
    pub discount: f32,
    /// Start each control step from the previous plan shifted by one step (and keep its
    /// elites). Default true.
    pub warm_start: bool,
    /// Sampler seed. Default 0.
    pub seed: u64,
}

impl Default for IcemConfig {
    fn default() -> Self {
        Self {
            population: 500,
            horizon: 10,
            iterations: 3,
            elites: 50,
            noise_beta: 2.0,
            decay: 1.25,
            keep_elites: 0.3,
            alpha: 0.1,
            init_std: 0.5,
            discount: 0.99,
            warm_start: true,
            seed: 0,
        }
    }
}

impl IcemConfig {
    /// Sequences sampled in iteration `i` (before kept elites and the mean are added).
    pub fn sampled(&self, i: usize) -> usize {
        let n = self.population as f64 / f64::from(self.decay).powi(i as i32);
        (n.round() as usize)
            .max(2 * self.elites)
            .min(self.population)
    }

    /// Elites carried from one iteration (or control step) to the next.
    pub fn kept(&self) -> usize {
        (f64::from(self.keep_elites) * self.elites as f64).round() as usize
    }

    /// The most model rows scored per control step (sampled, kept elites and the mean).
    pub fn rows_per_step(&self) -> usize {
        (0..self.iterations).map(|i| self.sampled(i)).sum::<usize>()
            + self.iterations * self.kept()
            + 1
    }

    /// Checks the settings: positive sizes, `1 ≤ elites ≤ population`, `noise_beta ≥ 0`,
    /// `decay ≥ 1`, `keep_elites` in [0, 1], `alpha` in [0, 1), a positive `init_std`.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |m: String| Err(PlanError::Config(format!("iCEM: {m}")));
        if self.population == 0 || self.horizon == 0 || self.iterations == 0 {
            return bad("population, horizon and iterations must be positive".into());
        }
        if self.elites == 0 || self.elites > self.population {
            return bad(format!(
                "elites must be in 1..={} (the population), got {}",
                self.population, self.elites
            ));
        }
        if !(self.noise_beta.is_finite() && self.noise_beta >= 0.0) {
            return bad(format!(
                "noise_beta must be finite and at least 0, got {}",
                self.noise_beta
            ));
        }
        if !(self.decay.is_finite() && self.decay >= 1.0) {
            return bad(format!("decay must be at least 1, got {}", self.decay));
        }
        if !(0.0..=1.0).contains(&self.keep_elites) {
            return bad(format!(
                "keep_elites is a fraction in [0, 1], got {}",
                self.keep_elites
            ));
        }
        if !(0.0..1.0).contains(&self.alpha) {
            return bad(format!("alpha must be in [0, 1), got {}", self.alpha));
        }
        if !(self.init_std.is_finite() && self.init_std > 0.0) {
            return bad(format!("init_std must be positive, got {}", self.init_std));
        }
        Ok(())
    }
}

/// Coloured Gaussian noise along a horizon: each sequence is a fixed linear map of independent
/// standard normals, the inverse real discrete Fourier transform with amplitudes `f^{−β/2}`,
/// scaled to unit variance at every step (β = 0 gives white noise).
///
/// The map is a `(horizon × horizon)` matrix built once: at the horizons planners use
/// (10-30) one small product per sequence costs less than an FFT plan's call, and it needs no
/// FFT crate.
#[derive(Debug, Clone)]
pub struct ColouredNoise {
    horizon: usize,
    /// `basis[r * horizon + t]`: the weight of input normal `r` in step `t`.
    basis: Vec<f32>,
}

impl ColouredNoise {
    /// The map for `horizon` steps and exponent `beta`.
    pub fn new(horizon: usize, beta: f32) -> Self {
        let h = horizon.max(1);
        let hf = h as f64;
        // Frequencies k/H for k = 0..=H/2; the zero frequency takes the lowest one's amplitude
        // (the usual cut-off, so that β > 0 does not give it infinite power).
        let amp = |k: usize| (k.max(1) as f64 / hf).powf(-f64::from(beta) / 2.0);
        let mut cols: Vec<Vec<f64>> = Vec::with_capacity(h);
        // Input 0: the zero frequency (a constant offset).
        cols.push(vec![amp(0); h]);
        let mut k = 1;
        while cols.len() < h {
            let w = 2.0 * std::f64::consts::PI * k as f64 / hf;
            if 2 * k == h {
                // Nyquist: a real cosine only.
                cols.push((0..h).map(|t| amp(k) * (w * t as f64).cos()).collect());
            } else {
                let s2 = std::f64::consts::SQRT_2;
                cols.push((0..h).map(|t| s2 * amp(k) * (w * t as f64).cos()).collect());
                if cols.len() < h {
                    cols.push((0..h).map(|t| s2 * amp(k) * (w * t as f64).sin()).collect());
                }
            }
            k += 1;
        }
        // Every step has the same variance Σᵣ basis[r][t]²; scale it to one.
        let var: f64 = cols.iter().map(|c| c[0] * c[0]).sum();
        let scale = 1.0 / var.sqrt();
        let basis = cols
            .iter()
            .flat_map(|c| c.iter().map(move |v| (v * scale) as f32))
            .collect();
        Self { horizon: h, basis }
    }

    /// Fills `out` (`horizon` values) with one noise sequence.
    pub fn sample(&self, rng: &mut StdRng, out: &mut [f32]) {
        out.fill(0.0);
        for r in 0..self.horizon {
            let z: f32 = StandardNormal.sample(rng);
            let row = &self.basis[r * self.horizon..(r + 1) * self.horizon];
            for (o, b) in out.iter_mut().zip(row) {
                *o += z * b;
            }
        }
    }
}

/// iCEM model-predictive control.
///
/// Falls and NaNs rank as [`Standing`] says; the executed action is the first step of the best
/// sequence scored during the control step.
pub struct Icem {
    cfg: IcemConfig,
    task: Arc<dyn Task>,
    rng: StdRng,
    noise: ColouredNoise,
    low: Vec<f32>,
    high: Vec<f32>,
    mean: Vec<f32>,
    /// Elites of the previous control step, shifted by one step (`horizon × action_dim` each).
    carried: Vec<Vec<f32>>,
}

impl Icem {
    /// An iCEM planner scoring sequences with `task`'s batched reward.
    pub fn new(cfg: IcemConfig, task: Arc<dyn Task>) -> Result<Self, PlanError> {
        cfg.validate()?;
        let (low, high) = task.action_bounds();
        Ok(Self {
            rng: StdRng::seed_from_u64(cfg.seed),
            noise: ColouredNoise::new(cfg.horizon, cfg.noise_beta),
            low: low.iter().map(|&v| v as f32).collect(),
            high: high.iter().map(|&v| v as f32).collect(),
            mean: Vec::new(),
            carried: Vec::new(),
            cfg,
            task,
        })
    }
}

impl Planner for Icem {
    fn plan(
        &mut self,
        obs: &[f64],
        model: &dyn DynamicsModel,
        ctx: &Context,
    ) -> Result<Vec<f64>, PlanError> {
        check_observation(obs, model.state_dim())?;
        let (h, ad) = (self.cfg.horizon, model.action_dim());
        let centre = centre(&self.low, &self.high);
        if self.mean.len() != h * ad || !self.cfg.warm_start {
            self.mean = centre.iter().copied().cycle().take(h * ad).collect();
            self.carried.clear();
        }
        let mut mean = self.mean.clone();
        let mut std: Vec<f32> = (0..h * ad)
            .map(|j| self.cfg.init_std * 0.5 * (self.high[j % ad] - self.low[j % ad]))
            .collect();
        let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let kept = self.cfg.kept();
        let mut best: (Option<Standing>, Vec<f32>) = (None, vec![0.0f32; h * ad]);
        let mut elites_prev: Vec<Vec<f32>> = std::mem::take(&mut self.carried);
        elites_prev.truncate(kept);
        let mut series = vec![0.0f32; h];
        for it in 0..self.cfg.iterations {
            // Candidates, each `h × ad` (time-major): sampled, then kept elites, then (last
            // iteration) the mean itself.
            let mut cands: Vec<Vec<f32>> = Vec::new();
            for _ in 0..self.cfg.sampled(it) {
                let mut seq = vec![0.0f32; h * ad];
                for k in 0..ad {
                    self.noise.sample(&mut self.rng, &mut series);
                    for (t, z) in series.iter().enumerate() {
                        let j = t * ad + k;
                        seq[j] = (mean[j] + std[j] * z).clamp(self.low[k], self.high[k]);
                    }
                }
                cands.push(seq);
            }
            cands.append(&mut elites_prev);
            if it + 1 == self.cfg.iterations {
                cands.push(mean.clone());
            }
            let n = cands.len();
            let mut actions = vec![0.0f32; h * n * ad];
            for (i, seq) in cands.iter().enumerate() {
                for t in 0..h {
                    let dst = (t * n + i) * ad;
                    actions[dst..dst + ad].copy_from_slice(&seq[t * ad..(t + 1) * ad]);
                }
            }
            let rows = sequence_returns(
                model,
                ctx,
                self.task.as_ref(),
                &o,
                &actions,
                h,
                self.cfg.discount,
            )?;
            let elites = top_k(&rows, self.cfg.elites);
            if best.0.is_none_or(|b| rows[elites[0]].rank(&b).is_gt()) {
                best.0 = Some(rows[elites[0]]);
                best.1.copy_from_slice(&cands[elites[0]]);
            }
            refit_to_elites(&mut mean, &mut std, self.cfg.alpha, elites.len(), |i, j| {
                cands[elites[i]][j]
            });
            elites_prev = elites
                .iter()
                .take(kept)
                .map(|&e| cands[e].clone())
                .collect();
        }
        // Warm start: the plan and the kept elites, shifted by one step; the freed last step
        // is the centre for the mean and a fresh sample's value for each elite.
        self.mean = shift_plan(&mean, &centre);
        self.carried = elites_prev
            .iter()
            .map(|e| {
                let last: Vec<f32> = (0..ad)
                    .map(|k| {
                        let z: f32 = StandardNormal.sample(&mut self.rng);
                        let j = (h - 1) * ad + k;
                        (self.mean[j] + std[j] * z).clamp(self.low[k], self.high[k])
                    })
                    .collect();
                shift_plan(e, &last)
            })
            .collect();
        Ok(best.1[..ad].iter().map(|&v| f64::from(v)).collect())
    }

    fn reset(&mut self) {
        self.mean.clear();
        self.carried.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sample autocorrelation at lag 1 and variance of many noise sequences.
    fn stats(beta: f32, h: usize) -> (f64, f64) {
        let noise = ColouredNoise::new(h, beta);
        let mut rng = StdRng::seed_from_u64(1);
        let mut s = vec![0.0f32; h];
        let (mut var, mut lag1, mut n) = (0.0, 0.0, 0.0);
        for _ in 0..20_000 {
            noise.sample(&mut rng, &mut s);
            for t in 0..h {
                var += f64::from(s[t] * s[t]);
                if t + 1 < h {
                    lag1 += f64::from(s[t] * s[t + 1]);
                }
            }
            n += 1.0;
        }
        (var / (n * h as f64), lag1 / (n * (h - 1) as f64))
    }

    #[test]
    fn white_noise_is_uncorrelated_and_coloured_noise_is_not() {
        for h in [7, 12] {
            let (var, lag) = stats(0.0, h);
            assert!((var - 1.0).abs() < 0.03, "β 0, H {h}: variance {var}");
            assert!(lag.abs() < 0.03, "β 0, H {h}: lag-1 correlation {lag}");
            let (var, lag) = stats(2.0, h);
            assert!((var - 1.0).abs() < 0.03, "β 2, H {h}: variance {var}");
            assert!(lag > 0.5, "β 2, H {h}: lag-1 correlation {lag}");
        }
    }

    #[test]
    fn bad_configs_are_errors() {
        let task: Arc<dyn Task> = Arc::new(crate::testing::ToyReach::default());
        let d = IcemConfig::default;
        for cfg in [
            IcemConfig {
                noise_beta: -0.5,
                ..d()
            },
            IcemConfig {
                keep_elites: 1.5,
                ..d()
            },
            IcemConfig {
                keep_elites: -0.1,
                ..d()
            },
            IcemConfig { decay: 0.5, ..d() },
            IcemConfig { elites: 0, ..d() },
            IcemConfig { elites: 600, ..d() },
            IcemConfig { alpha: 1.0, ..d() },
            IcemConfig {
                iterations: 0,
                ..d()
            },
        ] {
            assert!(
                matches!(
                    Icem::new(cfg.clone(), task.clone()),
                    Err(PlanError::Config(_))
                ),
                "{cfg:?} accepted"
            );
        }
        assert!(Icem::new(d(), task).is_ok());
    }

    #[test]
    fn shrinking_population_and_row_count() {
        let c = IcemConfig {
            population: 100,
            elites: 10,
            iterations: 4,
            decay: 2.0,
            keep_elites: 0.3,
            ..IcemConfig::default()
        };
        assert_eq!(
            (0..4).map(|i| c.sampled(i)).collect::<Vec<_>>(),
            [100, 50, 25, 20]
        );
        assert_eq!(c.rows_per_step(), 195 + 4 * 3 + 1);
    }
}
