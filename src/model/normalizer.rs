//! Running mean / standard deviation of model inputs and state deltas.

use serde::{Deserialize, Serialize};

/// Per-component running statistics (Welford), merged over all meta-training data and saved with
/// the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningStats {
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl RunningStats {
    /// Empty statistics of `dim` components.
    pub fn new(dim: usize) -> Self {
        Self {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    /// Adds one sample.
    pub fn update(&mut self, x: &[f32]) {
        self.count += 1.0;
        for ((m, s), &v) in self.mean.iter_mut().zip(self.m2.iter_mut()).zip(x) {
            let v = f64::from(v);
            let d = v - *m;
            *m += d / self.count;
            *s += d * (v - *m);
        }
    }

    /// Number of samples seen.
    pub fn count(&self) -> f64 {
        self.count
    }

    /// Means as f32.
    pub fn mean(&self) -> Vec<f32> {
        self.mean.iter().map(|&m| m as f32).collect()
    }

    /// Standard deviations as f32, floored at `min_std` so constant components do not blow up.
    pub fn std(&self, min_std: f32) -> Vec<f32> {
        self.m2
            .iter()
            .map(|&s| {
                let var = if self.count > 1.0 {
                    s / (self.count - 1.0)
                } else {
                    1.0
                };
                (var.sqrt() as f32).max(min_std)
            })
            .collect()
    }
}

/// Normalisation of the model input `(s, a)` and of the target `Δ = s' − s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Statistics of the concatenated input `[s, a]`.
    pub input: RunningStats,
    /// Statistics of the state delta.
    pub delta: RunningStats,
    /// Floor of every standard deviation (default 1e-6).
    pub min_std: f32,
    /// Input components held at 0 after normalisation (see `ModelConfig::ignored_inputs`).
    #[serde(default)]
    pub ignored: Vec<usize>,
}

impl Normalizer {
    /// Empty statistics for a model of the given sizes.
    pub fn new(state_dim: usize, action_dim: usize) -> Self {
        Self {
            input: RunningStats::new(state_dim + action_dim),
            delta: RunningStats::new(state_dim),
            min_std: 1e-6,
            ignored: Vec::new(),
        }
    }

    /// The same with input components `ignored` held at 0 after normalisation.
    pub fn with_ignored(mut self, ignored: Vec<usize>) -> Self {
        self.ignored = ignored;
        self
    }

    /// Per-component input scale `1 / σ`, 0 for ignored components: the normalised input is
    /// `(x − μ) · scale`, so an ignored component contributes nothing, in training and in the
    /// folded planner network alike.
    pub fn input_scale(&self) -> Vec<f32> {
        let mut scale: Vec<f32> = self
            .input
            .std(self.min_std)
            .iter()
            .map(|s| 1.0 / s)
            .collect();
        for &i in &self.ignored {
            if let Some(s) = scale.get_mut(i) {
                *s = 0.0;
            }
        }
        scale
    }

    /// Adds `n` transitions (row-major buffers).
    pub fn update(&mut self, states: &[f32], actions: &[f32], next_states: &[f32]) {
        let sd = self.delta.mean.len();
        let ad = self.input.mean.len() - sd;
        let mut x = vec![0.0; sd + ad];
        let mut d = vec![0.0; sd];
        for ((s, a), s2) in states
            .chunks_exact(sd)
            .zip(actions.chunks_exact(ad.max(1)))
            .zip(next_states.chunks_exact(sd))
        {
            x[..sd].copy_from_slice(s);
            x[sd..].copy_from_slice(&a[..ad]);
            for ((d, a), b) in d.iter_mut().zip(s2).zip(s) {
                *d = a - b;
            }
            self.input.update(&x);
            self.delta.update(&d);
        }
    }

    /// Normalised inputs `(x − μ) / σ` for `n` rows, as one `n × (sd + ad)` buffer.
    pub fn inputs(&self, states: &[f32], actions: &[f32]) -> Vec<f32> {
        let sd = self.delta.mean.len();
        let ad = self.input.mean.len() - sd;
        let (mu, scale) = (self.input.mean(), self.input_scale());
        let n = states.len() / sd;
        let mut out = Vec::with_capacity(n * (sd + ad));
        for i in 0..n {
            let row = states[i * sd..(i + 1) * sd]
                .iter()
                .chain(&actions[i * ad..(i + 1) * ad]);
            out.extend(
                row.zip(mu.iter().zip(&scale))
                    .map(|(v, (m, s))| (v - m) * s),
            );
        }
        out
    }

    /// Normalised targets `(s' − s − μ_Δ) / σ_Δ` for `n` rows.
    pub fn targets(&self, states: &[f32], next_states: &[f32]) -> Vec<f32> {
        let sd = self.delta.mean.len();
        let (mu, sigma) = (self.delta.mean(), self.delta.std(self.min_std));
        states
            .iter()
            .zip(next_states)
            .enumerate()
            .map(|(i, (s, s2))| (s2 - s - mu[i % sd]) / sigma[i % sd])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welford_matches_two_pass() {
        let xs = [1.0f32, 4.0, 2.0, 8.0, -3.0];
        let mut st = RunningStats::new(1);
        for x in xs {
            st.update(&[x]);
        }
        let mean = xs.iter().sum::<f32>() / 5.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / 4.0;
        assert!((st.mean()[0] - mean).abs() < 1e-6);
        assert!((st.std(0.0)[0] - var.sqrt()).abs() < 1e-5);
    }

    #[test]
    fn normalised_data_has_zero_mean_unit_std() {
        let mut n = Normalizer::new(1, 1);
        let s = [0.0f32, 1.0, 2.0, 3.0];
        let a = [1.0f32, -1.0, 1.0, -1.0];
        let s2 = [0.5f32, 1.0, 3.5, 3.0];
        n.update(&s, &a, &s2);
        let x = n.inputs(&s, &a);
        let t = n.targets(&s, &s2);
        let mean_t: f32 = t.iter().sum::<f32>() / 4.0;
        assert!(mean_t.abs() < 1e-6);
        let mean_x0: f32 = x.iter().step_by(2).sum::<f32>() / 4.0;
        assert!(mean_x0.abs() < 1e-6);
        let var_t: f32 = t.iter().map(|v| v * v).sum::<f32>() / 3.0;
        assert!((var_t - 1.0).abs() < 1e-5);
    }

    #[test]
    fn ignored_inputs_are_zero_whatever_their_value() {
        let mut n = Normalizer::new(2, 1).with_ignored(vec![0]);
        let s = [0.0f32, 1.0, 5.0, 2.0];
        let a = [1.0f32, -1.0];
        let s2 = [0.5f32, 1.5, 5.5, 2.5];
        n.update(&s, &a, &s2);
        let x = n.inputs(&[1e6, 1.0], &[1.0]);
        assert_eq!(x[0], 0.0);
        assert!(x[1].abs() > 0.1 && x[2].abs() > 0.1);
    }
}
