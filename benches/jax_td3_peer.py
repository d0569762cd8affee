"""The peer to beat (issue 4): the same-shaped TD3 update in JAX on this machine's CPU.

Same shapes as `trainer bench --learner`: observation 9, action 2, 400/300 ReLU networks, twin
critics, tanh actor, target smoothing (0.2, clip 0.5), gamma 0.99, tau 0.005, Adam (actor 1e-3,
critic 1e-4), policy delay 2 (here: every call updates the critics; every second call also the
actor and the targets, as shoal does). Prints ms per update at batch 256 and 4096, for one agent
and for three agents at once (the three roles as a JAX user would batch them: the update
`vmap`-ed over stacked parameters, one jit call for all three; wall time per agent update).
Run through benches/jax_td3_peer.sh, which installs JAX into a throwaway virtual environment.
"""
import time

import jax
import jax.numpy as jnp
import optax

OBS, ACT, H1, H2 = 9, 2, 400, 300


def init_mlp(key, sizes):
    params = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        k = jax.random.fold_in(key, i)
        lim = 1.0 / jnp.sqrt(a)
        params.append((jax.random.uniform(k, (a, b), minval=-lim, maxval=lim), jnp.zeros(b)))
    return params


def mlp(params, x):
    for w, b in params[:-1]:
        x = jax.nn.relu(x @ w + b)
    w, b = params[-1]
    return x @ w + b


def main():
    key = jax.random.PRNGKey(0)
    actor = init_mlp(key, [OBS, H1, H2, ACT])
    critic = (init_mlp(jax.random.fold_in(key, 1), [OBS + ACT, H1, H2, 1]),
              init_mlp(jax.random.fold_in(key, 2), [OBS + ACT, H1, H2, 1]))
    a_opt, c_opt = optax.adam(1e-3), optax.adam(1e-4)
    state = dict(actor=actor, critic=critic, actor_t=actor, critic_t=critic,
                 a_os=a_opt.init(actor), c_os=c_opt.init(critic))

    def q(cp, o, a):
        x = jnp.concatenate([o, a], 1)
        return mlp(cp[0], x), mlp(cp[1], x)

    def step(state, batch, key, do_actor):
        o, a, r, o2, d = batch
        eps = jnp.clip(0.2 * jax.random.normal(key, a.shape), -0.5, 0.5)
        a2 = jnp.clip(jnp.tanh(mlp(state["actor_t"], o2)) + eps, -1.0, 1.0)
        t1, t2 = q(state["critic_t"], o2, a2)
        y = jax.lax.stop_gradient(r + 0.99 * (1.0 - d) * jnp.minimum(t1, t2))

        def closs(cp):
            q1, q2 = q(cp, o, a)
            return 0.5 * (jnp.mean((q1 - y) ** 2) + jnp.mean((q2 - y) ** 2))

        cl, cg = jax.value_and_grad(closs)(state["critic"])
        cu, c_os = c_opt.update(cg, state["c_os"])
        critic = optax.apply_updates(state["critic"], cu)
        new = dict(state, critic=critic, c_os=c_os)
        if do_actor:
            def aloss(ap):
                return -jnp.mean(q(critic, o, jnp.tanh(mlp(ap, o)))[0])

            al, ag = jax.value_and_grad(aloss)(state["actor"])
            au, a_os = a_opt.update(ag, state["a_os"])
            actor = optax.apply_updates(state["actor"], au)
            soft = lambda t, s: jax.tree_util.tree_map(lambda x, y: 0.995 * x + 0.005 * y, t, s)
            new = dict(new, actor=actor, a_os=a_os, actor_t=soft(state["actor_t"], actor),
                       critic_t=soft(state["critic_t"], critic))
        return new, cl

    def stack3(tree):
        return jax.tree_util.tree_map(lambda x: jnp.stack([x, x, x]), tree)

    variants = {
        1: (jax.jit(lambda s, b, k: step(s, b, k, False)),
            jax.jit(lambda s, b, k: step(s, b, k, True)), state),
        3: (jax.jit(jax.vmap(lambda s, b, k: step(s, b, k, False))),
            jax.jit(jax.vmap(lambda s, b, k: step(s, b, k, True))), stack3(state)),
    }
    for batch_size in (256, 4096):
        for agents, (critic_only, with_actor, s) in variants.items():
            k = jax.random.PRNGKey(1)
            b = (jax.random.uniform(k, (batch_size, OBS)), jax.random.uniform(k, (batch_size, ACT)),
                 jax.random.uniform(k, (batch_size, 1)), jax.random.uniform(k, (batch_size, OBS)),
                 jnp.zeros((batch_size, 1)))
            keys = lambda i: jax.random.fold_in(k, i)
            if agents == 3:
                b = stack3(b)
                keys = lambda i: jnp.stack([jax.random.fold_in(k, 3 * i + j) for j in range(3)])
            for i in range(6):  # compile both variants
                s, cl = (with_actor if i % 2 else critic_only)(s, b, keys(i))
            cl.block_until_ready()
            n = 200 if batch_size == 256 else 20
            t0 = time.perf_counter()
            for i in range(n):
                s, cl = (with_actor if i % 2 else critic_only)(s, b, keys(i))
                jax.device_get(cl)  # read the losses back each update, as shoal does
            dt = (time.perf_counter() - t0) / (n * agents)
            print(f"| {batch_size} | JAX {jax.__version__} CPU (jit) | {agents} | "
                  f"{1.0 / dt:.1f} | {1000.0 * dt:.2f} |")


if __name__ == "__main__":
    main()
