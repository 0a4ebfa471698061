"""The off-policy training loop: act, store, update, evaluate, checkpoint.

Checkpoints are taken only between episodes (the first episode end after every
``checkpoint_every`` steps), so the environment needs no mid-episode snapshot: the run's
whole state is the agent, the replay buffer, the generators, the env's deployment-drawing
RNG and the counters below. A resumed run therefore repeats the uninterrupted one exactly
(on CPU), and a kill loses at most the steps since the last checkpoint.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from tqdm.auto import tqdm

from baselines.common.evaluation import evaluate_objective
from baselines.common.logger import RunLogger
from baselines.common.replay import ReplayBuffer
from baselines.common.seeding import Generators, numpy_state, set_numpy_state
from drone_charger_marl.deployment import Deployment
from drone_charger_marl.errors import ConfigError
from drone_charger_marl.joint import JointEnv


class OffPolicyAgent(Protocol):
    """What the loop needs from an algorithm."""

    def explore(self, obs: np.ndarray, mask: np.ndarray) -> tuple[tuple[int, np.ndarray], np.ndarray]:
        """(env action, the action vector to store in the replay buffer), with exploration noise."""
        ...

    def greedy(self, obs: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
        """The deterministic env action used for evaluation."""
        ...

    def update(self, replay: ReplayBuffer) -> dict[str, float]:
        """One gradient step; losses keyed under ``losses/``."""
        ...


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """Lengths and periods of the loop, in environment steps (stages)."""

    total_steps: int
    """Environment steps of training."""
    learning_starts: int
    """Updates start once the replay buffer holds this many transitions."""
    eval_every: int
    """Evaluate the greedy policy on the held-out deployments every this many steps (and at the end)."""
    checkpoint_every: int
    """Checkpoint at the first episode end after every this many steps (and at the end)."""
    log_every: int = 1000
    """Write loss and speed scalars every this many steps."""
    update_every: int = 1
    """One agent update at every env step that is a multiple of this (1: after every step)."""
    prior_steps: int = 0
    """Env steps the run already took before this loop (HaDMC's random pre-training collection):
    the step counter starts there, so that the budget ``total_steps`` counts them too."""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            least = 0 if field.name == "prior_steps" else 1
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ConfigError(f"{field.name} ({value!r}) must be an integer >= {least}.")
        if self.prior_steps >= self.total_steps:
            raise ConfigError(
                f"prior_steps ({self.prior_steps}) must be below total_steps ({self.total_steps}): "
                "the budget must leave env steps for training."
            )


@dataclasses.dataclass
class LoopState:
    """Counters of a run; part of every checkpoint."""

    steps: int = 0
    episodes: int = 0
    updates: int = 0
    best_objective: float = -1.0
    next_eval: int = 0
    next_checkpoint: int = 0

    def state_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class OffPolicyLoop:
    """Runs ``agent`` on ``env`` until ``cfg.total_steps``; hooks save checkpoints and the best policy.

    Args:
        env: the joint view over the training deployments.
        agent: the algorithm.
        replay: its replay buffer.
        cfg: lengths and periods.
        gens: the run's generators (the agent draws from the same ones).
        logger: where scalars go.
        eval_deployments: held-out deployments for the periodic evaluation.
        save_checkpoint: called with the loop's state dict; must persist the whole run.
        on_new_best: called with the evaluation scalars when the objective improves.
        seed: seeds the env's deployment draws on a fresh start.
    """

    def __init__(
        self,
        env: JointEnv,
        agent: OffPolicyAgent,
        replay: ReplayBuffer,
        cfg: LoopConfig,
        gens: Generators,
        logger: RunLogger,
        eval_deployments: Sequence[Deployment],
        save_checkpoint: Callable[[dict[str, Any]], None],
        on_new_best: Callable[[dict[str, float]], None],
        seed: int,
    ) -> None:
        self.env, self.agent, self.replay, self.cfg = env, agent, replay, cfg
        self.gens, self.logger = gens, logger
        self.eval_deployments = list(eval_deployments)
        self.save_checkpoint_hook, self.on_new_best = save_checkpoint, on_new_best
        self.seed = seed
        start = cfg.prior_steps
        self.state = LoopState(
            steps=start, next_eval=start + cfg.eval_every, next_checkpoint=start + cfg.checkpoint_every
        )
        self._env_rng_state: str | None = None
        self._started = False

    def state_dict(self) -> dict[str, Any]:
        # before the first reset the env's RNG is not the loop's yet (a pre-training phase may have
        # drawn from it): a run resumed from there seeds it afresh, as the uninterrupted run does
        rng = numpy_state(self.env.parallel.np_random) if self._started else None
        return {"counters": self.state.state_dict(), "env_rng": rng}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.state = LoopState(**state["counters"])
        self._env_rng_state = state["env_rng"]

    def _reset_env(self, first: bool) -> tuple[np.ndarray, dict[str, Any]]:
        self._started = True
        if first:
            obs, info = self.env.reset(seed=self.seed)
            if self._env_rng_state is None:
                return obs, info
            set_numpy_state(self.env.parallel.np_random, self._env_rng_state)
        return self.env.reset()

    def evaluate(self) -> dict[str, float]:
        scalars = evaluate_objective(self.agent.greedy, self.eval_deployments)
        self.logger.log(self.state.steps, scalars)
        if scalars["eval/objective"] > self.state.best_objective:
            self.state.best_objective = scalars["eval/objective"]
            self.on_new_best(scalars)
        return scalars

    def run(self, progress: bool = True) -> LoopState:
        st, cfg = self.state, self.cfg
        obs, info = self._reset_env(first=True)
        ep_return, ep_len = 0.0, 0
        losses: dict[str, float] = {}
        t0, s0 = time.perf_counter(), st.steps
        bar = tqdm(total=cfg.total_steps, initial=st.steps, disable=not progress, unit="step", smoothing=0.1)
        while st.steps < cfg.total_steps:
            env_action, stored = self.agent.explore(obs, info["action_mask"])
            next_obs, reward, term, trunc, info = self.env.step(env_action)
            # done is a true termination only: a time-limit truncation still bootstraps
            self.replay.add(obs, stored, reward, next_obs, term)
            obs = next_obs
            st.steps += 1
            ep_return += reward
            ep_len += 1
            bar.update(1)
            if len(self.replay) >= cfg.learning_starts and st.steps % cfg.update_every == 0:
                losses = self.agent.update(self.replay)
                st.updates += 1
            if st.steps % cfg.log_every == 0:
                speed = (st.steps - s0) / max(time.perf_counter() - t0, 1e-9)
                self.logger.log(st.steps, {**losses, "charts/steps_per_second": speed})
            if st.steps >= st.next_eval:
                st.next_eval += cfg.eval_every
                scalars = self.evaluate()
                bar.set_postfix(
                    eval_objective=f"{scalars['eval/objective']:.5f}", best=f"{st.best_objective:.5f}"
                )
            if term or trunc:
                m = info["metrics"]
                st.episodes += 1
                self.logger.log(
                    st.steps,
                    {
                        "charts/episodic_return": ep_return,
                        "charts/episode_length": ep_len,
                        "charts/objective": m["objective"],
                        "charts/success": float(m["success"]),
                    },
                )
                ep_return, ep_len = 0.0, 0
                if st.steps >= st.next_checkpoint:
                    while st.next_checkpoint <= st.steps:
                        st.next_checkpoint += cfg.checkpoint_every
                    self.logger.flush()
                    self.save_checkpoint_hook(self.state_dict())
                obs, info = self._reset_env(first=False)
        bar.close()
        if st.next_eval - cfg.eval_every < st.steps:  # the final policy has not been evaluated yet
            self.evaluate()
        self.logger.flush()
        self.save_checkpoint_hook(self.state_dict())
        return st
