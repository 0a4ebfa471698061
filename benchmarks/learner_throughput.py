"""Training throughput of the PPO core (``baselines.ppo``) against sb3-contrib's ``MaskablePPO``.

    python benchmarks/learner_throughput.py [--scenarios SA1 SA4] [--repeats 3] [--rollouts 2]

Training env-steps/s = env steps / wall seconds of collection plus updates (one torch thread, CPU,
the train split's deployments, ``reward="sparse"``; construction and a first, warm-up rollout are
not timed; no evaluation, logging or checkpoints). ``MaskablePPO`` runs on ``SB3JointVecEnv``
(``drone_charger_marl/sb3_vec.py``: the same native vector env behind SB3's ``VecEnv``) and is
timed through its own ``collect_rollouts`` + ``train``, which is what ``learn`` loops over.

(a) Identical settings: 256 envs x 64 steps a rollout, 4 epochs of 4,096-sample minibatches, 2 x 128
    tanh actor and critic, Discrete(6m) (joint action x time {4, 6, 8}) with the env's masks: our
    PPO-Mask configuration against MaskablePPO, so only collection and per-minibatch overhead can
    differ (our HPPO, the hybrid head, is shown beside them).
(b) Each at its own defaults, what a user would otherwise run: ours at ``PPOConfig``'s defaults
    (the ``paper`` budget's settings, which are (a)'s, so (a)'s measurement is reused) against MaskablePPO as this project ran it
    before (1 env, n_steps 2048, minibatch 64, 10 epochs, 2 x 256; ``MaskablePPO`` defaults
    otherwise), with the wall each would take for the paper's 8,000,000 env steps.

Repeats are interleaved (ours, theirs, ours, ...) and the medians reported. The last line reads
``learner_throughput: SA4 <ours> vs MaskablePPO <theirs> env-steps/s, ratio <R>x`` for (a).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable

import torch

PAPER_STEPS = 8_000_000
SAME = dict(num_envs=256, n_steps=64, n_epochs=4, minibatch_size=4096, hidden=(128, 128))


def ours(name: str, scenario: str, rollouts: int, **settings) -> Callable[[], dict[str, float]]:
    """A measurement of the PPO core: returns {steps, collect, update} of ``rollouts`` timed rollouts."""
    from baselines.ppo.config import competitor_config
    from baselines.ppo.train import PPORun

    def measure() -> dict[str, float]:
        cfg = competitor_config(name, total_steps=10**9, eval_every=10**9, checkpoint_every=10**9, **settings)
        with tempfile.TemporaryDirectory() as out:
            run = PPORun(name, scenario, cfg, 0, out)
            run.collector.start(0)
            run.iterate()  # warm-up
            steps = collect = update = 0.0
            for _ in range(rollouts):
                taken, _, seconds = run.iterate()
                steps, collect, update = (
                    steps + taken,
                    collect + seconds["collect"],
                    update + seconds["update"],
                )
        return {"steps": steps, "collect": collect, "update": update}

    return measure


def maskable(scenario: str, rollouts: int, vectorised: bool, **kwargs) -> Callable[[], dict[str, float]]:
    """A measurement of MaskablePPO: on ``SB3JointVecEnv(256)`` (``vectorised``) or one ``JointEnv``."""
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines.common.splits import train_eval_split
    from drone_charger_marl.joint import DiscreteJointActions, JointEnv
    from drone_charger_marl.sb3_vec import SB3JointVecEnv

    train_deps, _ = train_eval_split(scenario, 20)

    def measure() -> dict[str, float]:
        if vectorised:
            env = SB3JointVecEnv(256, deployments=train_deps, reward="sparse")
        else:
            env = DummyVecEnv(
                [lambda: DiscreteJointActions(JointEnv(deployments=train_deps, reward="sparse"))]
            )
        model = MaskablePPO("MlpPolicy", env, seed=0, device="cpu", verbose=0, **kwargs)
        model._setup_learn(10**9)
        callback = model._init_callback(None)
        callback.on_training_start(locals(), globals())
        per_rollout = model.n_steps * env.num_envs

        def one() -> tuple[float, float]:
            t0 = time.perf_counter()
            model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
            t1 = time.perf_counter()
            model.train()
            return t1 - t0, time.perf_counter() - t1

        one()  # warm-up
        collect = update = 0.0
        for _ in range(rollouts):
            c, u = one()
            collect, update = collect + c, update + u
        return {"steps": float(per_rollout * rollouts), "collect": collect, "update": update}

    return measure


SB3_SAME = dict(
    n_steps=64,
    batch_size=4096,
    n_epochs=4,
    learning_rate=3e-4,
    gamma=0.999,
    gae_lambda=0.95,
    clip_range=0.2,
    ent_coef=0.01,
    policy_kwargs={"net_arch": [128, 128]},  # separate 2 x 128 pi and vf MLPs, tanh (SB3's PPO default)
)
SB3_OLD_DEFAULTS = dict(
    n_steps=2048,
    batch_size=64,
    n_epochs=10,
    gamma=0.995,
    ent_coef=0.01,
    policy_kwargs={"net_arch": [256, 256]},
)


def rate(results: list[dict[str, float]]) -> dict[str, float]:
    speeds = [r["steps"] / (r["collect"] + r["update"]) for r in results]
    return {
        "rate": statistics.median(speeds),
        "collect": statistics.median(r["steps"] / r["collect"] for r in results),
        "update_share": statistics.median(r["update"] / (r["collect"] + r["update"]) for r in results),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=["SA1", "SA4"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--rollouts", type=int, default=2, help="timed rollouts a measurement (after a warm-up one)"
    )
    parser.add_argument(
        "--sb3-default-rollouts", type=int, default=1, help="timed 2048-step rollouts of (b)'s MaskablePPO"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    final: dict[str, tuple[float, float]] = {}
    from baselines.ppo.config import PPOConfig

    defaults_are_same = all(getattr(PPOConfig(), k) == v for k, v in SAME.items())
    for scenario in args.scenarios:
        learners = {
            "(a) ours PPO-Mask": ours("PPO-Mask", scenario, args.rollouts, **SAME),
            "(a) MaskablePPO": maskable(scenario, args.rollouts, True, **SB3_SAME),
            "(a) ours HPPO": ours("HPPO", scenario, args.rollouts, **SAME),
            "(b) ours PPO-Mask, defaults": ours("PPO-Mask", scenario, args.rollouts),
            "(b) MaskablePPO, defaults": maskable(
                scenario, args.sb3_default_rollouts, False, **SB3_OLD_DEFAULTS
            ),
        }
        if defaults_are_same:  # then (b)'s ours is (a)'s ours: measured once
            del learners["(b) ours PPO-Mask, defaults"]
        results: dict[str, list[dict[str, float]]] = {k: [] for k in learners}
        for r in range(args.repeats):
            for label, measure in learners.items():
                results[label].append(measure())
                print(f"  {scenario} repeat {r + 1}: {label} {results[label][-1]}", flush=True)
        print(f"\n{scenario}: training env-steps/s (collection + updates), medians of {args.repeats}")
        print("| learner | env-steps/s | collection env-steps/s | update share | 8,000,000 steps take |")
        print("|---|---|---|---|---|")
        rates = {k: rate(v) for k, v in results.items()}
        if defaults_are_same:
            rates = {**rates, "(b) ours PPO-Mask, defaults": rates["(a) ours PPO-Mask"]}
            rates["(b) MaskablePPO, defaults"] = rates.pop("(b) MaskablePPO, defaults")
        for label, r in rates.items():
            hours = PAPER_STEPS / r["rate"] / 3600
            wall = f"{hours:.1f} h" if hours >= 1 else f"{hours * 60:.0f} min"
            print(f"| {label} | {r['rate']:,.0f} | {r['collect']:,.0f} | {r['update_share']:.0%} | {wall} |")
        a_ours, a_theirs = rates["(a) ours PPO-Mask"]["rate"], rates["(a) MaskablePPO"]["rate"]
        b_ours, b_theirs = (
            rates["(b) ours PPO-Mask, defaults"]["rate"],
            rates["(b) MaskablePPO, defaults"]["rate"],
        )
        print(
            f"(a) identical settings: {a_ours / a_theirs:.2f}x; (b) own defaults: {b_ours / b_theirs:.1f}x\n"
        )
        final[scenario] = (a_ours, a_theirs)
    scenario = "SA4" if "SA4" in final else args.scenarios[-1]
    a_ours, a_theirs = final[scenario]
    print(
        f"learner_throughput: {scenario} {a_ours:.0f} vs MaskablePPO {a_theirs:.0f} env-steps/s, "
        f"ratio {a_ours / a_theirs:.2f}x"
    )


if __name__ == "__main__":
    main()
