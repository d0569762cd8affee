//! A replay ring on the learner's device: one tensor per field, `N` rows written per environment
//! step, mini-batches sampled on the device by uniform random indices.

use burn::tensor::{Device, Distribution, Int, Tensor};

use crate::td3::Batch;

/// The ring.
pub struct Replay {
    obs: Tensor<2>,
    act: Tensor<2>,
    reward: Tensor<2>,
    next_obs: Tensor<2>,
    terminated: Tensor<2>,
    capacity: usize,
    len: usize,
    pos: usize,
    device: Device,
}

impl Replay {
    /// An empty ring of `capacity` rows.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize, device: &Device) -> Self {
        let z = |d: usize| Tensor::<2>::zeros([capacity, d], device);
        Replay {
            obs: z(obs_dim),
            act: z(act_dim),
            reward: z(1),
            next_obs: z(obs_dim),
            terminated: z(1),
            capacity,
            len: 0,
            pos: 0,
            device: device.clone(),
        }
    }

    /// Rows stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends the rows of one step (all `N × ·`), overwriting the oldest when full.
    pub fn push(&mut self, b: &Batch) {
        let n = b.obs.dims()[0];
        assert!(
            n <= self.capacity,
            "a step of {n} rows does not fit a replay of {}",
            self.capacity
        );
        let first = n.min(self.capacity - self.pos);
        self.write(self.pos, 0..first, b);
        if first < n {
            self.write(0, first..n, b);
        }
        self.pos = (self.pos + n) % self.capacity;
        self.len = (self.len + n).min(self.capacity);
    }

    fn write(&mut self, at: usize, rows: std::ops::Range<usize>, b: &Batch) {
        let k = rows.len();
        let put = |dst: Tensor<2>, src: &Tensor<2>| {
            let d = src.dims()[1];
            dst.slice_assign([at..at + k, 0..d], src.clone().slice([rows.clone(), 0..d]))
        };
        self.obs = put(self.obs.clone(), &b.obs);
        self.act = put(self.act.clone(), &b.act);
        self.reward = put(self.reward.clone(), &b.reward);
        self.next_obs = put(self.next_obs.clone(), &b.next_obs);
        self.terminated = put(self.terminated.clone(), &b.terminated);
    }

    /// A uniform mini-batch of `size` rows (with replacement).
    pub fn sample(&self, size: usize) -> Batch {
        assert!(self.len > 0, "sampling an empty replay");
        let idx = Tensor::<1, Int>::random(
            [size],
            Distribution::Uniform(0.0, self.len as f64),
            &self.device,
        );
        Batch {
            obs: self.obs.clone().select(0, idx.clone()),
            act: self.act.clone().select(0, idx.clone()),
            reward: self.reward.clone().select(0, idx.clone()),
            next_obs: self.next_obs.clone().select(0, idx.clone()),
            terminated: self.terminated.clone().select(0, idx),
        }
    }
}
