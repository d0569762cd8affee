//! Where the time of one TD3 update goes on burn `flex` (batch 256, 400/300): a quick profile of
//! burn's autodiff learner (`LearnerEngine::Burn`; `Td3::new` on the CPU device is the hand-written
//! learner, which `trainer bench --learner` measures against it).
use std::time::Instant;

use burn::tensor::{Device, Distribution, Tensor};
use shoal::config::Td3Config;
use shoal::learn::td3::{Batch, LearnerEngine, Td3, soft_update};

fn main() {
    let device = Device::flex();
    let cfg = Td3Config::default();
    let mut agent = Td3::with_engine(9, 2, cfg.clone(), &device, LearnerEngine::Burn);
    let rnd =
        |r: usize, c: usize| Tensor::<2>::random([r, c], Distribution::Uniform(-1.0, 1.0), &device);
    let b = Batch {
        obs: rnd(256, 9),
        act: rnd(256, 2),
        reward: rnd(256, 1),
        next_obs: rnd(256, 9),
        discount: rnd(256, 1),
        demo: None,
    };
    for _ in 0..5 {
        agent.update(&b);
    }
    let t = Instant::now();
    for _ in 0..40 {
        agent.update(&b);
    }
    println!(
        "update: {:.2} ms",
        t.elapsed().as_secs_f64() * 1000.0 / 40.0
    );
    let t = Instant::now();
    for _ in 0..40 {
        let _ = agent.act(b.obs.clone()).into_data();
    }
    println!(
        "act (256 rows): {:.2} ms",
        t.elapsed().as_secs_f64() * 1000.0 / 40.0
    );
    let m = shoal::learn::td3::Mlp::new(11, 1, [400, 300], &device.clone().autodiff());
    let tm = m.clone();
    let t = Instant::now();
    let mut tm2 = tm;
    for _ in 0..40 {
        tm2 = soft_update(tm2, &m, 0.005);
    }
    let _ = burn::module::Module::num_params(&tm2);
    println!(
        "soft_update one critic: {:.2} ms",
        t.elapsed().as_secs_f64() * 1000.0 / 40.0
    );
    let x = rnd(256, 11);
    let t = Instant::now();
    for _ in 0..40 {
        let y = m.forward(x.clone().autodiff());
        let _ = y.mean().into_scalar::<f32>();
    }
    println!(
        "critic forward (autodiff device): {:.2} ms",
        t.elapsed().as_secs_f64() * 1000.0 / 40.0
    );
    let t = Instant::now();
    for _ in 0..40 {
        let y = m.forward(x.clone().autodiff());
        let g = y.mean().backward();
        drop(g);
    }
    println!(
        "critic forward+backward: {:.2} ms",
        t.elapsed().as_secs_f64() * 1000.0 / 40.0
    );
}
