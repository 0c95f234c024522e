//! [`ReplayBuffer`]: a fixed-capacity ring of transitions for off-policy learning (SAC).
//!
//! Transitions are stored as flat `f32` arrays (one row per transition) that grow up to the
//! capacity and are then overwritten oldest first, so a small run never allocates the full
//! capacity. Only `terminated` is stored: a time-limit truncation is an ordinary transition whose
//! next state is bootstrapped.

use rand::Rng;

/// A sampled minibatch, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// `n × observation_dim` observations.
    pub obs: Vec<f32>,
    /// `n × action_dim` actions.
    pub actions: Vec<f32>,
    /// `n` rewards.
    pub rewards: Vec<f32>,
    /// `n × observation_dim` next observations.
    pub next_obs: Vec<f32>,
    /// `n` flags: 1.0 where the next observation is terminal (no bootstrap), else 0.0.
    pub terminated: Vec<f32>,
}

impl Batch {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the batch has no row.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// A ring buffer of `(s, a, r, s', terminated)` transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    observation_dim: usize,
    action_dim: usize,
    capacity: usize,
    /// Next row to overwrite once the buffer is full.
    head: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<f32>,
}

/// The raw arrays of a buffer, in storage order (see [`ReplayBuffer::parts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayParts {
    /// Observation length.
    pub observation_dim: usize,
    /// Action length.
    pub action_dim: usize,
    /// Capacity in transitions.
    pub capacity: usize,
    /// Next row to overwrite once full.
    pub head: usize,
    /// `len × observation_dim`.
    pub obs: Vec<f32>,
    /// `len × action_dim`.
    pub actions: Vec<f32>,
    /// `len`.
    pub rewards: Vec<f32>,
    /// `len × observation_dim`.
    pub next_obs: Vec<f32>,
    /// `len`, 0.0 or 1.0.
    pub terminated: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty buffer holding at most `capacity` transitions (at least one).
    pub fn new(observation_dim: usize, action_dim: usize, capacity: usize) -> Self {
        Self {
            observation_dim,
            action_dim,
            capacity: capacity.max(1),
            head: 0,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
        }
    }

    /// Observation length.
    pub fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// Action length.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Maximum number of transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Stores a transition, overwriting the oldest one when full. Slices must have the buffer's
    /// dimensions (checked in debug builds; the learner checks them before calling).
    pub fn push(
        &mut self,
        obs: &[f64],
        action: &[f32],
        reward: f64,
        next_obs: &[f64],
        terminated: bool,
    ) {
        debug_assert_eq!(obs.len(), self.observation_dim);
        debug_assert_eq!(action.len(), self.action_dim);
        debug_assert_eq!(next_obs.len(), self.observation_dim);
        let (od, ad) = (self.observation_dim, self.action_dim);
        let term = if terminated { 1.0 } else { 0.0 };
        if self.len() < self.capacity {
            self.obs.extend(obs.iter().map(|&v| v as f32));
            self.actions.extend_from_slice(action);
            self.rewards.push(reward as f32);
            self.next_obs.extend(next_obs.iter().map(|&v| v as f32));
            self.terminated.push(term);
        } else {
            let i = self.head;
            for (d, s) in self.obs[i * od..(i + 1) * od].iter_mut().zip(obs) {
                *d = *s as f32;
            }
            self.actions[i * ad..(i + 1) * ad].copy_from_slice(action);
            self.rewards[i] = reward as f32;
            for (d, s) in self.next_obs[i * od..(i + 1) * od].iter_mut().zip(next_obs) {
                *d = *s as f32;
            }
            self.terminated[i] = term;
        }
        self.head = (self.head + 1) % self.capacity;
    }

    /// Draws `n` rows uniformly with replacement (empty batch if the buffer is empty).
    pub fn sample(&self, rng: &mut impl Rng, n: usize) -> Batch {
        let len = self.len();
        if len == 0 {
            return Batch::default();
        }
        let (od, ad) = (self.observation_dim, self.action_dim);
        let mut b = Batch {
            obs: Vec::with_capacity(n * od),
            actions: Vec::with_capacity(n * ad),
            rewards: Vec::with_capacity(n),
            next_obs: Vec::with_capacity(n * od),
            terminated: Vec::with_capacity(n),
        };
        for _ in 0..n {
            let i = rng.random_range(0..len);
            b.obs.extend_from_slice(&self.obs[i * od..(i + 1) * od]);
            b.actions
                .extend_from_slice(&self.actions[i * ad..(i + 1) * ad]);
            b.rewards.push(self.rewards[i]);
            b.next_obs
                .extend_from_slice(&self.next_obs[i * od..(i + 1) * od]);
            b.terminated.push(self.terminated[i]);
        }
        b
    }

    /// The raw arrays (for saving).
    pub fn parts(&self) -> ReplayParts {
        ReplayParts {
            observation_dim: self.observation_dim,
            action_dim: self.action_dim,
            capacity: self.capacity,
            head: self.head,
            obs: self.obs.clone(),
            actions: self.actions.clone(),
            rewards: self.rewards.clone(),
            next_obs: self.next_obs.clone(),
            terminated: self.terminated.clone(),
        }
    }

    /// Rebuilds a buffer from [`ReplayBuffer::parts`], checking that the arrays agree.
    pub fn from_parts(p: ReplayParts) -> Result<Self, String> {
        let len = p.rewards.len();
        let checks = [
            ("obs", p.obs.len(), len * p.observation_dim),
            ("actions", p.actions.len(), len * p.action_dim),
            ("next_obs", p.next_obs.len(), len * p.observation_dim),
            ("terminated", p.terminated.len(), len),
        ];
        for (what, got, want) in checks {
            if got != want {
                return Err(format!(
                    "replay `{what}` holds {got} values, expected {want} for {len} transitions"
                ));
            }
        }
        if p.capacity == 0 || len > p.capacity || p.head >= p.capacity {
            return Err(format!(
                "replay has {len} transitions, head {} and capacity {}",
                p.head, p.capacity
            ));
        }
        if len < p.capacity && p.head != len % p.capacity {
            return Err(format!(
                "replay is not full ({len} of {}) but its head is {}",
                p.capacity, p.head
            ));
        }
        Ok(Self {
            observation_dim: p.observation_dim,
            action_dim: p.action_dim,
            capacity: p.capacity,
            head: p.head,
            obs: p.obs,
            actions: p.actions,
            rewards: p.rewards,
            next_obs: p.next_obs,
            terminated: p.terminated,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    #[test]
    fn ring_overwrites_oldest_and_stores_termination() {
        let mut b = ReplayBuffer::new(1, 1, 3);
        for i in 0..5 {
            let x = i as f64;
            b.push(&[x], &[x as f32], x, &[x + 1.0], i == 4);
        }
        assert_eq!(b.len(), 3);
        // Rows 0 and 1 were overwritten by transitions 3 and 4.
        let p = b.parts();
        assert_eq!(p.rewards, vec![3.0, 4.0, 2.0]);
        assert_eq!(p.terminated, vec![0.0, 1.0, 0.0]);
        assert_eq!(p.head, 2);
        let again = ReplayBuffer::from_parts(p).unwrap();
        assert_eq!(again, b);
    }

    #[test]
    fn samples_are_stored_rows_and_seeded() {
        let mut b = ReplayBuffer::new(2, 1, 100);
        for i in 0..10 {
            let x = i as f64;
            b.push(&[x, -x], &[0.5], 2.0 * x, &[x + 1.0, -x - 1.0], false);
        }
        let s1 = b.sample(&mut StdRng::seed_from_u64(3), 32);
        let s2 = b.sample(&mut StdRng::seed_from_u64(3), 32);
        assert_eq!(s1, s2);
        assert_eq!(s1.len(), 32);
        for r in 0..32 {
            let x = s1.obs[2 * r];
            assert_eq!(s1.obs[2 * r + 1], -x);
            assert_eq!(s1.rewards[r], 2.0 * x);
            assert_eq!(s1.next_obs[2 * r], x + 1.0);
        }
    }

    #[test]
    fn inconsistent_parts_are_rejected() {
        let mut b = ReplayBuffer::new(2, 1, 4);
        b.push(&[0.0, 0.0], &[0.0], 0.0, &[0.0, 0.0], false);
        let mut p = b.parts();
        p.obs.pop();
        assert!(ReplayBuffer::from_parts(p).is_err());
        let mut p = b.parts();
        p.head = 3;
        assert!(ReplayBuffer::from_parts(p).is_err());
    }
}
