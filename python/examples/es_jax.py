#!/usr/bin/env python3
"""Trains a small formation controller from Python with JAX on the CPU: evolution strategies
(antithetic Gaussian perturbations, centred ranks, Adam) on linear-tanh policies, one per role,
where every row of the batched environment flies its own perturbation.

It is the smallest complete training loop on `shoal.FormationVecEnv`, not shoal's learner (TD3 in
Rust, `trainer train`). The task: formation keeping without obstacles, 200 decisions per episode.

    pip install "jax[cpu]"   # next to the shoal package
    python python/examples/es_jax.py [--generations 30] [--pairs 128] [--seed 0]

Prints one line per generation (mean return of the unperturbed policy's neighbourhood, and the
formation-distance error at the end of the horizon) and the final policy's numbers.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import shoal

HORIZON = 200


def make_env(n, seed):
    return shoal.FormationVecEnv(num_envs=n, seed=seed, set={
        "obstacles.on_path": 0, "obstacles.count": 0, "env.max_steps": HORIZON,
        "observation": "extended", "env.desired_speed": 2.0})


def init_params(env, key):
    dims = [env.single_observation_space[v].shape[0] for v in ("leader", "left", "right")]
    params = []
    for d in dims:
        key, k = jax.random.split(key)
        params.append({"w": 0.01 * jax.random.normal(k, (d, 2)), "b": jnp.zeros(2)})
    return params


@jax.jit
def act(params, obs):
    """Actions of every row for its own parameters: params leaves have a leading row axis."""
    return jnp.tanh(jnp.einsum("nd,nda->na", obs, params["w"]) + params["b"])


def rollout(env, population, gen):
    """Sum of all vehicles' rewards of each row until its episode first ends (or the horizon)."""
    obs, _ = env.reset(seed=gen)
    n = env.num_envs
    total = np.zeros(n)
    alive = np.ones(n, bool)
    for _ in range(HORIZON):
        actions = np.stack([np.asarray(act(population[r], jnp.asarray(obs[name])))
                            for name, r in zip(env.vehicles, env.roles)], axis=1)
        obs, rew, term, trunc, info = env.step(actions)
        total += np.where(alive, rew.sum(axis=1), 0.0)
        alive &= ~(term | trunc)
    return total


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--generations", type=int, default=30)
    ap.add_argument("--pairs", type=int, default=128)
    ap.add_argument("--sigma", type=float, default=0.05)
    ap.add_argument("--lr", type=float, default=0.02)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    n = 2 * a.pairs
    env = make_env(n, a.seed)
    key = jax.random.PRNGKey(a.seed)
    params = init_params(env, key)
    flat, unravel = jax.flatten_util.ravel_pytree(params)
    m = jnp.zeros_like(flat)
    v = jnp.zeros_like(flat)
    start = time.time()
    for gen in range(1, a.generations + 1):
        key, k = jax.random.split(key)
        eps = jax.random.normal(k, (a.pairs, flat.size))
        eps = jnp.concatenate([eps, -eps])
        thetas = flat + a.sigma * eps
        rows = jax.vmap(unravel)(thetas)
        fitness = rollout(env, rows, 1000 * a.seed + gen)
        ranks = np.argsort(np.argsort(fitness)) / (n - 1) - 0.5
        grad = -(jnp.asarray(ranks) @ eps) / (n * a.sigma)
        m = 0.9 * m + 0.1 * grad
        v = 0.999 * v + 0.001 * grad ** 2
        flat = flat - a.lr * (m / (1 - 0.9 ** gen)) / (jnp.sqrt(v / (1 - 0.999 ** gen)) + 1e-8)
        print(f"generation {gen:3d}: mean return {fitness.mean():9.1f} (best {fitness.max():8.1f}) "
              f"| {n * HORIZON * gen / (time.time() - start):7.0f} formation-steps/s", flush=True)
    # The final policy, unperturbed, on fresh episodes.
    final = jax.vmap(unravel)(jnp.broadcast_to(flat, (n, flat.size)))
    first = jax.vmap(unravel)(jnp.broadcast_to(jax.flatten_util.ravel_pytree(params)[0], (n, flat.size)))
    ret_final = rollout(env, final, 10 ** 6).mean()
    ret_first = rollout(env, first, 10 ** 6).mean()
    print(f"untrained policy: mean return {ret_first:.1f}; trained: {ret_final:.1f} "
          f"({a.generations} generations, {time.time() - start:.0f} s)")


if __name__ == "__main__":
    import jax.flatten_util  # noqa: F401  (ravel_pytree)
    main()
