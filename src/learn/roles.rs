//! The agents' roles at work: each vehicle's observation slice goes to the actor of its role
//! (leader, left followers, right followers; [`crate::config::ROLES`]), and the actions come back
//! in vehicle order.

use burn::tensor::Tensor;

use crate::config::{Config, ROLES, role_of};
use crate::learn::td3::Td3;
use crate::sim::env::EnvParams;

/// Deterministic actions of every vehicle, one forward pass per agent: `n × (nveh · 2)`.
pub fn act_all(agents: &[Td3], cfg: &Config, p: &EnvParams, obs: &Tensor<2>) -> Tensor<2> {
    act_roles(&|r, x| agents[r].act(x), cfg, p, obs)
}

/// [`act_all`] for any actors: `act(role, observations of that role) → actions`.
pub fn act_roles(
    act: &dyn Fn(usize, Tensor<2>) -> Tensor<2>,
    cfg: &Config,
    p: &EnvParams,
    obs: &Tensor<2>,
) -> Tensor<2> {
    let n = obs.dims()[0];
    let mut per_vehicle: Vec<Option<Tensor<2>>> = vec![None; p.nveh];
    for r in 0..ROLES.len() {
        let vs: Vec<usize> = (0..p.nveh).filter(|v| role_of(cfg, *v) == r).collect();
        if vs.is_empty() {
            continue;
        }
        let x = Tensor::cat(
            vs.iter()
                .map(|v| {
                    obs.clone()
                        .slice([0..n, p.obs_offset[*v]..p.obs_offset[*v] + p.obs_dim[*v]])
                })
                .collect(),
            0,
        );
        let a = act(r, x);
        for (i, v) in vs.iter().enumerate() {
            per_vehicle[*v] = Some(a.clone().slice([i * n..(i + 1) * n, 0..2]));
        }
    }
    Tensor::cat(
        per_vehicle
            .into_iter()
            .map(|a| a.expect("every vehicle has a role"))
            .collect(),
        1,
    )
}
