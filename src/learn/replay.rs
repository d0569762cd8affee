//! A replay ring on the learner's device: one tensor per field, `N` rows written per environment
//! step, mini-batches sampled on the device by uniform random indices.

use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::sim::rng::{Key, Stream, draw_u32};

use crate::learn::td3::Batch;

/// The ring's fields, in [`Replay::fields`] order.
#[derive(Clone, Copy)]
enum Field {
    Obs,
    Act,
    Reward,
    NextObs,
    Discount,
    Demo,
}

/// The ring.
pub struct Replay {
    /// obs, act, reward, next_obs, discount: `capacity × ·` each. Held as `Option` so a write
    /// can take the tensor out and hand it to `slice_assign` uniquely owned — burn then writes in
    /// place instead of copying the whole buffer (measured: 120 ms a step at 1e6 rows otherwise).
    fields: [Option<Tensor<2>>; 6],
    /// Whether any pushed batch carried demonstration flags; until then the flag column stays
    /// zero without being written, and samples carry no flags.
    demos: bool,
    capacity: usize,
    len: usize,
    pos: usize,
    device: Device,
}

impl Replay {
    /// Whether every stored value is finite (a diagnosis after a non-finite loss: non-finite
    /// transitions point at the environment, finite ones at the learner).
    pub fn is_finite(&self) -> bool {
        self.fields.iter().flatten().all(|t| {
            self.len == 0
                || t.clone()
                    .slice([0..self.len])
                    .is_finite()
                    .all()
                    .into_scalar::<bool>()
        })
    }

    /// An empty ring of `capacity` rows.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize, device: &Device) -> Self {
        let z = |d: usize| Some(Tensor::<2>::zeros([capacity, d], device));
        Replay {
            fields: [z(obs_dim), z(act_dim), z(1), z(obs_dim), z(1), z(1)],
            demos: false,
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
        self.demos |= b.demo.is_some();
        let no_demo;
        let demo = match &b.demo {
            Some(d) => Some(d),
            None if self.demos => {
                no_demo = Tensor::<2>::zeros([b.obs.dims()[0], 1], &self.device);
                Some(&no_demo)
            }
            None => None,
        };
        let fields = [
            (Field::Obs, &b.obs),
            (Field::Act, &b.act),
            (Field::Reward, &b.reward),
            (Field::NextObs, &b.next_obs),
            (Field::Discount, &b.discount),
        ];
        for (f, src) in fields.into_iter().chain(demo.map(|d| (Field::Demo, d))) {
            let d = src.dims()[1];
            let dst = self.fields[f as usize]
                .take()
                .expect("replay field present");
            self.fields[f as usize] =
                Some(dst.slice_assign([at..at + k, 0..d], src.clone().slice([rows.clone(), 0..d])));
        }
    }

    fn field(&self, f: Field) -> Tensor<2> {
        self.fields[f as usize]
            .clone()
            .expect("replay field present")
    }

    /// The per-element statistics of the stored observations (`train.td3.obs_norm`).
    pub fn obs_statistics(&self) -> crate::learn::obs_norm::ObsNorm {
        let obs = self.field(Field::Obs).slice([0..self.len.max(1)]);
        let dim = obs.dims()[1];
        let rows = obs
            .into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .expect("f32 observations");
        crate::learn::obs_norm::ObsNorm::from_rows(&rows, dim)
    }

    /// A uniform mini-batch of `size` rows (with replacement), the indices drawn from the
    /// counter generator under `key` (a learner's [`crate::learn::td3::Td3::key`]).
    pub fn sample(&self, size: usize, key: Key) -> Batch {
        assert!(self.len > 0, "sampling an empty replay");
        let len = self.len as u64;
        let rows: Vec<i64> = (0..size as u32)
            .map(|i| ((draw_u32(key, Stream::Learner, (1 << 30) | i) as u64 * len) >> 32) as i64)
            .collect();
        let idx = Tensor::<1, Int>::from_data(TensorData::new(rows, [size]), &self.device);
        Batch {
            obs: self.field(Field::Obs).select(0, idx.clone()),
            act: self.field(Field::Act).select(0, idx.clone()),
            reward: self.field(Field::Reward).select(0, idx.clone()),
            next_obs: self.field(Field::NextObs).select(0, idx.clone()),
            discount: self.field(Field::Discount).select(0, idx.clone()),
            demo: self.demos.then(|| self.field(Field::Demo).select(0, idx)),
        }
    }
}
