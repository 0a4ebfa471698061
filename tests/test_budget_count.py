"""A budget counts every env step a learner takes on its training environments.

Each learned competitor of the registry is trained at the ``smoke`` budget (SA1, seed 0) while
the step methods of every env class are counted:

- ``DroneChargerParallelEnv.step``: one stage; every single-env path goes through it (``JointEnv``
  and its ``DiscreteJointActions`` / ``BoxJointActions`` adapters, SB3's ``DummyVecEnv`` around them);
- ``JointVectorEnv.step`` and ``ParallelVectorEnv.step``: ``num_envs`` stages a call (batched;
  ``SB3JointVecEnv`` steps a ``JointVectorEnv``).

Training steps are every step taken outside evaluation: the random pre-training collection
(HaDMC's R_pi) and warm-up (HyAR, SB3's ``learning_starts``) included. Evaluation episodes on the
held-out train deployments, used only to choose the best policy, are NOT training steps: every
step taken while ``baselines.common.evaluation.evaluate_objective`` runs is counted apart, and the
test only checks that some were taken (so that the split is real). ``Simulator.step`` is counted
too, so that a learner stepping a simulator around the env classes would show.

The training count must equal the budget's ``env_steps`` exactly, for every learner: the
rollout learners stop on the budget, not at the next rollout boundary (the PPO core's HPPO and
PPO-Mask cut their last rollout to the steps left, its last row taken by only the envs needed;
docs/baselines.md, "Hyperparameters"), and so do the off-policy learners on the vector env
(``num_envs`` > 1, the ``1M`` budget's collection: our loop's last step is taken by only the envs
needed; SB3's budget must be whole vector steps).
"""

from __future__ import annotations

import inspect
import pathlib
from typing import Any

import pytest

from drone_charger_marl.env import DroneChargerParallelEnv
from drone_charger_marl.simulator import Simulator
from drone_charger_marl.vector import JointVectorEnv, ParallelVectorEnv
from leaderboard.competitors import Budget, competitor_names, get_budget, get_competitor

EXPECTED = ("HaDMC", "HaDMC-AAE", "HaDMC-ML", "DQN", "TD3", "PPO-Mask", "HPPO", "HyAR")
LEARNED = [n for n in competitor_names() if get_competitor(n).is_learned]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class StepCounter:
    """Env stages taken for training and for evaluation; filled by the ``steps`` fixture."""

    def __init__(self, evaluating: Any) -> None:
        self.train = 0
        self.eval = 0
        self.sim_train = 0
        self.vector_train = 0
        self.flag = evaluating
        """conftest's ``evaluating`` flag: on while a held-out evaluation runs."""

    @property
    def evaluating(self) -> bool:
        return self.flag.on

    def add(self, n: int, vector: bool = False) -> None:
        if self.evaluating:
            self.eval += n
        else:
            self.train += n
            self.vector_train += n if vector else 0


@pytest.fixture
def steps(monkeypatch, evaluating) -> StepCounter:
    counter = StepCounter(evaluating)

    def counting(original: Any, stages: Any, vector: bool = False) -> Any:
        def step(self: Any, *args: Any, **kwargs: Any) -> Any:
            counter.add(stages(self), vector)
            return original(self, *args, **kwargs)

        return step

    monkeypatch.setattr(DroneChargerParallelEnv, "step", counting(DroneChargerParallelEnv.step, lambda e: 1))
    for cls in (JointVectorEnv, ParallelVectorEnv):
        monkeypatch.setattr(cls, "step", counting(cls.step, lambda e: e.num_envs, vector=True))
    sim_step = Simulator.step

    def simulator_step(self: Simulator, *args: Any, **kwargs: Any) -> Any:
        if not counter.evaluating:
            counter.sim_train += 1
        return sim_step(self, *args, **kwargs)

    monkeypatch.setattr(Simulator, "step", simulator_step)

    return counter


def _train(name: str, budget: Budget, out: pathlib.Path) -> pathlib.Path:
    """``train`` of ``name`` on SA1, seed 0, on CPU, one thread, no progress bar: through
    ``TrainOptions`` when the competitor's ``train`` takes ``options``, else as keywords."""
    train = get_competitor(name).train
    assert train is not None
    params = inspect.signature(train).parameters
    if "options" in params:
        from drone_charger_marl.protocol import TrainOptions

        return train("SA1", budget, 0, out, TrainOptions(device="cpu", threads=1, progress=False))
    wanted = {"device": "cpu", "threads": 1, "progress": False}
    takes_all = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    return train("SA1", budget, 0, out, **{k: v for k, v in wanted.items() if takes_all or k in params})


def test_every_learned_competitor_is_counted() -> None:
    assert set(EXPECTED) <= set(LEARNED), f"learned competitors {LEARNED} lack some of {EXPECTED}"


@pytest.mark.parametrize("name", LEARNED)
def test_smoke_budget_counts_every_training_env_step(name: str, steps: StepCounter, tmp_path) -> None:
    budget = get_budget("smoke")
    assert budget.env_steps == 2000
    checkpoint = _train(name, budget, tmp_path / "run")
    assert pathlib.Path(checkpoint).is_file()
    print(f"{name}: {steps.train} training steps, {steps.eval} evaluation steps (not counted)")
    assert steps.train == budget.env_steps, (
        f"{name} took {steps.train} training env steps on the {budget.name!r} budget of {budget.env_steps}"
    )
    assert steps.eval > 0, f"{name} ran no held-out evaluation through evaluate_objective"
    assert steps.sim_train == steps.train - steps.vector_train, (
        f"{name} stepped {steps.sim_train} simulator stages outside the env classes' "
        f"{steps.train - steps.vector_train} steps"
    )


@pytest.mark.parametrize("name", [n for n in ("DQN", "PPO-Mask", "HPPO") if n in LEARNED])
def test_a_budget_inside_a_collection_is_not_exceeded(name: str, steps: StepCounter, tmp_path) -> None:
    """301 steps: inside DQN's train_freq of 4, and not a multiple of the PPO core's 16 envs."""
    _train(name, Budget("smoke", 301), tmp_path / "run")
    assert steps.train == 301


@pytest.mark.parametrize(("name", "num_envs"), [("HaDMC", 3), ("HyAR", 3), ("TD3", 4)])
def test_a_vector_env_run_takes_exactly_the_budget(
    name: str, num_envs: int, steps: StepCounter, tmp_path
) -> None:
    """``num_envs`` > 1 (the ``1M`` budget's collection): 1,000 steps, not a multiple of 3 for our
    loop (its last step is taken by one env), a multiple of 4 for SB3 (which steps all its envs)."""
    from drone_charger_marl.protocol import TrainOptions

    options = TrainOptions(
        device="cpu", threads=1, progress=False, overrides={"num_envs": num_envs, "gradient_steps": 2}
    )
    get_competitor(name).train("SA1", Budget("smoke", 1000), 0, tmp_path / "run", options)
    assert steps.train == 1000
    assert steps.vector_train == 1000 - (500 if name == "HaDMC" else 0)  # HaDMC's R_pi: one env
    assert steps.sim_train == steps.train - steps.vector_train
