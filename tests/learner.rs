//! The TD3 learner alone, on a task with a known optimum, on the CPU (`flex`) backend: a
//! contextual bandit where the state s ∈ [-1, 1]² is drawn anew each (one-step) episode and the
//! reward is −|a − s|². The optimum is a = s with return 0; a uniformly random policy gets −4/3 on
//! average. A few seconds of training must bring the deterministic policy above −0.1. Also: the
//! replay ring wraps and samples what was stored.

use burn::tensor::{Device, Distribution, Tensor, TensorData};
use shoal::config::Td3Config;
use shoal::learn::obs_norm::ObsNorm;
use shoal::learn::replay::Replay;
use shoal::learn::td3::{Batch, LearnerEngine, Td3};

mod common;
use common::TempDir;

fn bandit_batch(n: usize, policy: Option<&Td3>, noise: f32, device: &Device) -> (Batch, f32) {
    let s = Tensor::<2>::random([n, 2], Distribution::Uniform(-1.0, 1.0), device);
    let a = match policy {
        Some(p) => (p.act(s.clone())
            + Tensor::<2>::random([n, 2], Distribution::Normal(0.0, noise as f64), device))
        .clamp(-1.0, 1.0),
        None => Tensor::<2>::random([n, 2], Distribution::Uniform(-1.0, 1.0), device),
    };
    let r = (a.clone() - s.clone()).powi_scalar(2).sum_dim(1).neg();
    let mean = r.clone().mean().into_scalar::<f32>();
    let b = Batch {
        obs: s.clone(),
        act: a,
        reward: r,
        next_obs: s,
        discount: Tensor::<2>::zeros([n, 1], device),
        demo: None,
    };
    (b, mean)
}

/// With scalar critics, and with distributional ones (C51 on 51 atoms over the bandit's rewards,
/// [-8, 0]).
#[test]
fn td3_learns_a_contextual_bandit_to_near_its_optimum() {
    for atoms in [0u32, 51] {
        learns_the_bandit(atoms);
    }
}

fn learns_the_bandit(atoms: u32) {
    let device = Device::flex();
    device.seed(7);
    let cfg = Td3Config {
        hidden: [64, 64],
        critic_lr: 1e-3,
        batch_size: 128,
        critic_atoms: atoms,
        critic_v_min: -8.0,
        critic_v_max: 0.0,
        ..Td3Config::default()
    };
    let mut agent = Td3::new(2, 2, cfg.clone(), &device);
    let mut replay = Replay::new(20_000, 2, 2, &device);
    let (b, random_return) = bandit_batch(4096, None, 0.0, &device);
    replay.push(&b);
    let (_, untrained) = bandit_batch(4096, Some(&agent), 0.0, &device);
    for _ in 0..600 {
        let (b, _) = bandit_batch(16, Some(&agent), 0.3, &device);
        replay.push(&b);
        let batch = replay.sample(cfg.batch_size, agent.key());
        let stats = agent.update(&batch);
        assert!(stats.critic_loss.is_finite());
    }
    let (_, trained) = bandit_batch(4096, Some(&agent), 0.0, &device);
    assert!(
        (random_return + 4.0 / 3.0).abs() < 0.1,
        "random policy: {random_return}"
    );
    assert!(
        trained > -0.1,
        "atoms {atoms}: trained return {trained} (untrained {untrained}, optimum 0)"
    );
    assert!(agent.is_finite());
}

#[test]
fn replay_wraps_around_and_samples_stored_rows() {
    let device = Device::flex();
    let mut r = Replay::new(5, 1, 1, &device);
    for k in 0..3 {
        let v: Vec<f32> = (0..3).map(|i| (3 * k + i) as f32).collect();
        let t = Tensor::<2>::from_data(TensorData::new(v, [3, 1]), &device);
        r.push(&Batch {
            obs: t.clone(),
            act: t.clone(),
            reward: t.clone(),
            next_obs: t.clone(),
            discount: t,
            demo: None,
        });
    }
    assert_eq!(r.len(), 5);
    // Rows 0..8 went into a ring of 5 in order, so it holds the last five: 4, 5, 6, 7, 8.
    let s = r.sample(200, shoal::sim::rng::Key::new(0, 0, 0));
    let got = s.obs.into_data().as_slice::<f32>().unwrap().to_vec();
    let mut seen: Vec<i32> = got.iter().map(|x| *x as i32).collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen, vec![4, 5, 6, 7, 8]);
    let a = s.act.into_data().as_slice::<f32>().unwrap().to_vec();
    assert_eq!(a, got, "fields of one row stay together");
}

#[test]
fn replay_tells_whether_it_holds_a_non_finite_transition() {
    let device = Device::flex();
    let mut r = Replay::new(8, 2, 1, &device);
    let batch = |reward: f32| {
        let col = |v: f32, c: usize| {
            Tensor::<2>::from_data(TensorData::new(vec![v; 2 * c], [2, c]), &device)
        };
        Batch {
            obs: col(0.5, 2),
            act: col(0.1, 1),
            reward: col(reward, 1),
            next_obs: col(0.5, 2),
            discount: col(0.0, 1),
            demo: None,
        }
    };
    assert!(r.is_finite(), "an empty ring");
    r.push(&batch(-1.0));
    assert!(r.is_finite());
    r.push(&batch(f32::NAN));
    assert!(!r.is_finite(), "a NaN reward");
    // The ring wraps: after eight finite rows the NaN ones are overwritten.
    for _ in 0..4 {
        r.push(&batch(-1.0));
    }
    assert!(r.is_finite(), "the NaN rows were overwritten");
}

/// With `bc_weight` the actor imitates demonstration rows where the critic gives no direction: a
/// constant reward (−1, so the Q normalisation is well defined), demonstrations acting `a = −s`, so the behaviour-cloning term alone decides.
/// Without demonstration flags the same updates leave the actor where it was.
#[test]
fn behaviour_cloning_term_pulls_the_actor_to_demonstrated_actions() {
    let device = Device::flex();
    device.seed(3);
    let train = |bc: f32, flagged: bool| {
        let cfg = Td3Config {
            hidden: [32, 32],
            critic_lr: 1e-3,
            batch_size: 128,
            bc_weight: bc,
            ..Td3Config::default()
        };
        let mut agent = Td3::new(2, 2, cfg.clone(), &device);
        let s = Tensor::<2>::random([2048, 2], Distribution::Uniform(-0.8, 0.8), &device);
        let b = Batch {
            obs: s.clone(),
            act: s.clone().neg(),
            reward: Tensor::<2>::ones([2048, 1], &device).neg(),
            next_obs: s.clone(),
            discount: Tensor::<2>::zeros([2048, 1], &device),
            demo: Some(if flagged {
                Tensor::<2>::ones([2048, 1], &device)
            } else {
                Tensor::<2>::zeros([2048, 1], &device)
            }),
        };
        let mut replay = Replay::new(4096, 2, 2, &device);
        replay.push(&b);
        for _ in 0..400 {
            let batch = replay.sample(cfg.batch_size, agent.key());
            agent.update(&batch);
        }
        let err = (agent.act(s.clone()) + s).powi_scalar(2).sum_dim(1).mean();
        err.into_scalar::<f32>()
    };
    let imitating = train(5.0, true);
    let unflagged = train(5.0, false);
    // An actor that outputs ~0 is 2 · 0.8² / 3 ≈ 0.43 away from the demonstrations.
    assert!(
        imitating < 0.03,
        "squared error to the demonstrations: {imitating} (without flags {unflagged})"
    );
    assert!(
        unflagged > 5.0 * imitating,
        "without flags: {unflagged} vs {imitating}"
    );
}

/// The CPU path's hand-written update (`shoal::learn::td3::cpu`) against burn's autodiff learner, the
/// oracle: from the same weights and on the same batches, eight updates (four actor and target
/// updates) give the same losses and the same networks, with and without the behaviour-cloning
/// term, with the critics' layer normalisation (`train.td3.critic_layer_norm`), with the observation
/// standardisation (`train.td3.obs_norm`) and with distributional critics (`train.td3.critic_atoms`). A wrong gradient, Adam step or schedule moves the parameters by ~1e-3 or more after one
/// update (the learning rates); float reassociation stays near 1e-6.
#[test]
fn hand_written_cpu_update_matches_burns_autodiff() {
    let device = Device::flex();
    let close = |a: f32, b: f32, what: &str| {
        assert!(
            (a - b).abs() <= 1e-4 * (1.0 + a.abs().max(b.abs())),
            "{what}: burn {a} vs cpu {b}"
        );
    };
    // (behaviour cloning, critics' layer norm, observation standardisation, atoms)
    for (bc, norm, standardise, atoms) in [
        (0.0f32, false, false, 0u32),
        (2.5, false, false, 0),
        (0.0, true, false, 0),
        (0.0, false, true, 0),
        (0.0, false, false, 21),
        (2.5, true, false, 21),
    ] {
        let cfg = Td3Config {
            hidden: [64, 48],
            critic_lr: 1e-3,
            batch_size: 96,
            bc_weight: bc,
            critic_layer_norm: norm,
            critic_atoms: atoms,
            critic_v_min: -3.0,
            critic_v_max: 3.0,
            ..Td3Config::default()
        };
        let mut oracle =
            Td3::with_engine(9, 2, cfg.clone(), &device, LearnerEngine::Burn).seeded(5, 1);
        let mut cpu = Td3::new(9, 2, cfg.clone(), &device).seeded(5, 1);
        assert!(cpu.engine() == LearnerEngine::Cpu && oracle.engine() == LearnerEngine::Burn);
        cpu.start_from(&oracle);
        // The same networks without the case's feature (the critics' layer normalisation, or the
        // observation standardisation; for distributional critics, another support): it must
        // change the update.
        let plain_cfg = if atoms > 0 {
            Td3Config {
                critic_v_min: -5.0,
                critic_v_max: 4.0,
                ..cfg.clone()
            }
        } else {
            Td3Config {
                critic_layer_norm: if standardise { norm } else { !norm },
                ..cfg.clone()
            }
        };
        let mut plain = Td3::new(9, 2, plain_cfg, &device).seeded(5, 1);
        plain.start_from(&oracle);
        if standardise {
            // Both engines see the same standardised batches (`train.td3.obs_norm`).
            let n = ObsNorm {
                mean: (0..9).map(|i| 0.1 * i as f32 - 0.3).collect(),
                std: (0..9).map(|i| 0.3 + 0.2 * i as f32).collect(),
            };
            oracle.set_obs_norm(n.clone());
            cpu.set_obs_norm(n);
        }
        assert_eq!(cpu.actor_params(), oracle.actor_params());
        // A critic has one output, or one logit per atom.
        let width = cpu.critic_params()[5].len();
        assert_eq!(width, (atoms as usize).max(1), "critic outputs");
        assert_eq!(oracle.critic_params()[5].len(), width);
        let start = cpu.actor_params();
        for u in 0..8u64 {
            let n = cfg.batch_size;
            let col = |c: usize, salt: u32| {
                let v: Vec<f32> = (0..(n * c) as u32)
                    .map(|i| {
                        let k = shoal::sim::rng::Key::new(u, salt, i);
                        shoal::sim::rng::normal(k, shoal::sim::rng::Stream::Learner, 0)
                            .clamp(-1.0, 1.0)
                    })
                    .collect();
                Tensor::<2>::from_data(TensorData::new(v, [n, c]), &device)
            };
            let b = Batch {
                obs: col(9, 0),
                act: col(2, 1),
                reward: col(1, 2),
                next_obs: col(9, 3),
                discount: col(1, 4)
                    .lower_equal_elem(0.8)
                    .float()
                    .mul_scalar(cfg.gamma),
                demo: (bc > 0.0).then(|| col(1, 5).greater_elem(0.0).float()),
            };
            let (so, sc) = (oracle.update(&b), cpu.update(&b));
            let sp = plain.update(&b);
            // (A distributional critic's cross-entropy starts near log A whatever its target, so
            // that case compares the trained critics below instead.)
            assert!(
                atoms > 0 || (sp.critic_loss - sc.critic_loss).abs() > 1e-4 * sc.critic_loss.abs(),
                "update {u}: the critic loss is the same with and without the feature (layer norm {norm}, standardised {standardise}, atoms {atoms})"
            );
            close(so.critic_loss, sc.critic_loss, "critic loss");
            close(so.q_mean, sc.q_mean, "mean Q");
            assert_eq!(so.actor_loss.is_some(), sc.actor_loss.is_some(), "schedule");
            if let (Some(a), Some(b)) = (so.actor_loss, sc.actor_loss) {
                close(a, b, "actor loss");
            }
        }
        if atoms > 0 {
            let apart = max_abs_diff(plain.critic_params(), cpu.critic_params());
            assert!(
                apart > 1e-4,
                "the support does not change the critics ({apart})"
            );
        }
        let moved = max_abs_diff(start, cpu.actor_params());
        assert!(moved > 1e-3, "the actor trained (moved {moved})");
        let da = max_abs_diff(oracle.actor_params(), cpu.actor_params());
        let dc = max_abs_diff(oracle.critic_params(), cpu.critic_params());
        assert!(
            da < 1e-5 && dc < 1e-5,
            "bc {bc}, layer norm {norm}, standardised {standardise}, atoms {atoms}: actor differs by {da}, critics by {dc}"
        );
        let obs = Tensor::<2>::random([32, 9], Distribution::Uniform(-1.0, 1.0), &device);
        let (ao, ac) = (oracle.act(obs.clone()), cpu.act(obs.clone()));
        let d = (ao - ac).abs().max().into_scalar::<f32>();
        assert!(d < 1e-5, "actions differ by {d}");
        // The target (Polyak-averaged) actor, which evaluation uses, agrees across engines too,
        // and it is not the online one.
        let target = shoal::config::EvalActor::Target;
        let (to, tc) = (
            oracle.act_as(target, obs.clone()),
            cpu.act_as(target, obs.clone()),
        );
        let d = (to.clone() - tc).abs().max().into_scalar::<f32>();
        assert!(d < 1e-5, "target actions differ by {d}");
        let apart = (to - cpu.act(obs)).abs().max().into_scalar::<f32>();
        assert!(apart > 1e-6, "target and online actors act alike ({apart})");
    }
}

/// A checkpoint holds everything the next update depends on (networks, targets, Adam moments and
/// step counts, the update counter), in one format for both engines: a learner loaded from it
/// makes the same updates as the one that wrote it — bit for bit with the same engine, to float
/// rounding across engines (CPU ↔ burn autodiff); with scalar and with distributional critics,
/// and a distributional checkpoint is refused, naming its critic file, by a scalar learner.
#[test]
fn checkpoints_round_trip_within_and_across_learner_engines() {
    for atoms in [0u32, 11] {
        checkpoints_round_trip(atoms);
    }
}

fn checkpoints_round_trip(atoms: u32) {
    let device = Device::flex();
    let cfg = Td3Config {
        hidden: [32, 24],
        batch_size: 64,
        critic_atoms: atoms,
        critic_v_min: -2.0,
        critic_v_max: 2.0,
        ..Td3Config::default()
    };
    let (s, _) = bandit_batch(512, None, 0.0, &device);
    let mut replay = Replay::new(1024, 2, 2, &device);
    replay.push(&s);
    let make = |burn: bool| {
        let t = if burn {
            Td3::with_engine(2, 2, cfg.clone(), &device, LearnerEngine::Burn)
        } else {
            Td3::new(2, 2, cfg.clone(), &device)
        };
        t.seeded(9, 0)
    };
    for (writer_burn, reader_burn) in [(false, false), (false, true), (true, false), (true, true)] {
        let mut a = make(writer_burn);
        for _ in 0..5 {
            let b = replay.sample(cfg.batch_size, a.key());
            a.update(&b);
        }
        let dir = TempDir::new(&format!("ckpt-{writer_burn}-{reader_burn}"));
        a.save(&dir).unwrap();
        let mut b = make(reader_burn);
        b.load(&dir).unwrap();
        assert_eq!(b.updates, 5);
        let fresh = make(reader_burn);
        for _ in 0..3 {
            let batch = replay.sample(cfg.batch_size, a.key());
            a.update(&batch);
            b.update(&batch);
        }
        let case = format!(
            "atoms {atoms}, written by {}, read by {}",
            name(writer_burn),
            name(reader_burn)
        );
        if atoms > 0 {
            let scalar = Td3Config {
                critic_atoms: 0,
                ..cfg.clone()
            };
            let mut other = Td3::with_engine(2, 2, scalar, &device, engine(reader_burn));
            let e = other
                .load(&dir)
                .expect_err("a scalar learner loads C51 critics");
            assert!(e.contains("critic.bpk"), "{case}: {e}");
        }
        let (da, dc) = (
            max_abs_diff(a.actor_params(), b.actor_params()),
            max_abs_diff(a.critic_params(), b.critic_params()),
        );
        if writer_burn == reader_burn {
            assert!(da == 0.0 && dc == 0.0, "{case}: actor {da}, critics {dc}");
        } else {
            assert!(da < 1e-5 && dc < 1e-5, "{case}: actor {da}, critics {dc}");
        }
        // Not vacuous: a learner that kept its initial networks is far from them.
        let far = max_abs_diff(fresh.actor_params(), b.actor_params());
        assert!(
            far > 1e-3,
            "{case}: loaded actor within {far} of a fresh one"
        );
    }
}

/// The largest absolute difference between two parameter lists, element by element.
fn max_abs_diff(x: Vec<Vec<f32>>, y: Vec<Vec<f32>>) -> f32 {
    x.iter()
        .flatten()
        .zip(y.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max)
}

fn engine(burn: bool) -> LearnerEngine {
    if burn {
        LearnerEngine::Burn
    } else {
        LearnerEngine::Cpu
    }
}

fn name(burn: bool) -> &'static str {
    if burn {
        "burn autodiff"
    } else {
        "the CPU learner"
    }
}

/// The distributional update on a wgpu device (burn's autodiff there, the GPU path's learner;
/// here the software adapter) equals the CPU learner's: the dense projection and the
/// `[batch, atoms, atoms]` tensors run on the device as on the host.
#[test]
fn distributional_critics_update_alike_on_the_software_adapter() {
    let Some(gpu) = shoal::gpu::device::test_adapter("distributional_critics_on_wgpu") else {
        return;
    };
    let (host, dev) = (Device::flex(), gpu.device.clone());
    let cfg = Td3Config {
        hidden: [32, 24],
        critic_lr: 1e-3,
        batch_size: 64,
        critic_atoms: 21,
        critic_v_min: -3.0,
        critic_v_max: 3.0,
        ..Td3Config::default()
    };
    let mut cpu = Td3::new(5, 2, cfg.clone(), &host).seeded(3, 0);
    let mut wgpu = Td3::new(5, 2, cfg.clone(), &dev).seeded(3, 0);
    assert_eq!(wgpu.engine(), LearnerEngine::Burn);
    wgpu.start_from(&cpu);
    for u in 0..4u64 {
        let n = cfg.batch_size;
        let col = |c: usize, salt: u32| -> Vec<f32> {
            (0..(n * c) as u32)
                .map(|i| {
                    let k = shoal::sim::rng::Key::new(u, salt, i);
                    shoal::sim::rng::normal(k, shoal::sim::rng::Stream::Learner, 0).clamp(-1.0, 1.0)
                })
                .collect()
        };
        let (obs, act, rew, next) = (col(5, 0), col(2, 1), col(1, 2), col(5, 3));
        let disc: Vec<f32> = col(1, 4)
            .iter()
            .map(|x| if *x <= 0.8 { cfg.gamma } else { 0.0 })
            .collect();
        let on = |d: &Device| {
            let t = |v: &Vec<f32>, c: usize| {
                Tensor::<2>::from_data(TensorData::new(v.clone(), [n, c]), d)
            };
            Batch {
                obs: t(&obs, 5),
                act: t(&act, 2),
                reward: t(&rew, 1),
                next_obs: t(&next, 5),
                discount: t(&disc, 1),
                demo: None,
            }
        };
        let (sc, sg) = (cpu.update(&on(&host)), wgpu.update(&on(&dev)));
        assert!(
            (sc.critic_loss - sg.critic_loss).abs() < 1e-4 * (1.0 + sc.critic_loss.abs()),
            "update {u}: critic loss {} on the host, {} on wgpu",
            sc.critic_loss,
            sg.critic_loss
        );
    }
    let (da, dc) = (
        max_abs_diff(cpu.actor_params(), wgpu.actor_params()),
        max_abs_diff(cpu.critic_params(), wgpu.critic_params()),
    );
    assert!(
        da < 1e-4 && dc < 1e-4,
        "actor differs by {da}, critics by {dc}"
    );
}
