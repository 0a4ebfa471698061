"""HaDMC: config, decoder, losses, mutual learning, ablations, training, policy, leaderboard, latent study."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

import leaderboard.cli as cli
from baselines.common.seeding import make_generators
from baselines.common.time_map import TimeMap
from drone_charger_marl.episodes import replay_stages, run_episode
from drone_charger_marl.errors import CheckpointError, ConfigError
from drone_charger_marl.joint import JointEnv
from drone_charger_marl.standard_set import load_deployments
from hadmc.agent import HaDMCAgent, build_decoder
from hadmc.competitor import make_policy
from hadmc.config import VARIANT_NAMES, HaDMCConfig, budget_config
from hadmc.decoder import nearest_action
from hadmc.latent_study import frequency_variance, latent_study
from hadmc.losses import discriminator_loss, encoder_adversarial_loss, reconstruction_loss
from hadmc.policy import HaDMCPolicy
from hadmc.pretrain import DecoderTrainer, collect_random_transitions
from hadmc.trainer import train_hadmc
from leaderboard.competitors import COMPETITORS

torch.set_num_threads(1)

TINY = dict(
    pretrain_buffer_size=600,
    pretrain_steps=30,
    pretrain_batch_size=128,
    batch_size=32,
    total_steps=900,  # 600 of R_pi's collection, then 300 of policy training
    eval_every=150,
    checkpoint_every=100,
    eval_deployments=3,
    hidden=(32, 32),
    decoder_hidden=(32, 32),
)


def test_defaults_are_the_papers_table() -> None:
    c = HaDMCConfig()
    assert (c.kappa1, c.kappa2, c.lr, c.gamma, c.tau, c.policy_delay, c.batch_size, c.buffer_size) == (
        6,
        14,
        4e-5,
        0.995,
        5e-3,
        30,
        256,
        10_000,
    )
    assert (c.exploration_noise, c.target_noise, c.alpha1, c.alpha2) == (0.1, 0.4, 0.5, 0.5)
    assert (c.pretrain_buffer_size, c.pretrain_steps, c.pretrain_batch_size, c.total_steps) == (
        100_000,
        200_000,
        1024,
        8_000_000,
    )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("variant", "nope"),
        ("kappa1", 0),
        ("kappa2", 1.5),
        ("lr", 0.0),
        ("gamma", 1.2),
        ("alpha1", 1.0),
        ("hidden", (0,)),
        ("hidden", [64]),
        ("latent_percentile", 50.0),
        ("total_steps", 100),  # below pretrain_buffer_size: R_pi would eat the budget
        ("pretrain_steps", -1),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        HaDMCConfig(**{field: value})


def test_config_round_trips_and_rejects_unknown_fields() -> None:
    c = HaDMCConfig(variant="no_ml", hidden=(64, 32))
    assert HaDMCConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ConfigError, match="unknown"):
        HaDMCConfig.from_dict({"kappa3": 1})
    with pytest.raises(ConfigError, match="budget"):
        budget_config("huge", 10)


def test_ablations_are_what_the_docs_say() -> None:
    full, no_aae, no_ml = (HaDMCConfig(variant=v) for v in ("full", "no_aae", "no_ml"))
    assert (full.uses_aae, full.mutual_learning, full.x_dim) == (True, True, 14)
    assert (no_aae.uses_aae, no_aae.mutual_learning, no_aae.x_dim) == (False, False, 1)
    assert (no_ml.uses_aae, no_ml.mutual_learning, no_ml.x_dim) == (True, False, 14)
    gen = torch.Generator().manual_seed(0)
    assert build_decoder(no_aae, 78, 4, gen).aae is None
    assert build_decoder(full, 78, 4, gen).aae.cond_dim == 6 + 78  # (a_emb, s)
    assert build_decoder(no_ml, 78, 4, gen).aae.cond_dim == 0


def test_embedding_table_init_and_nearest_action_respects_the_mask() -> None:
    dec = build_decoder(HaDMCConfig(), 78, 4, torch.Generator().manual_seed(0))
    w = dec.table.weight.detach()
    assert w.shape == (8, 6) and float(w.abs().max()) <= 1.0 and float(w.std()) > 0.3
    codes = dec.table.codes().detach().numpy()
    for i in range(8):
        assert nearest_action(codes[i], codes, None) == i
        mask = np.ones(8, dtype=np.int8)
        mask[i] = 0
        assert nearest_action(codes[i], codes, mask) != i
    only = np.zeros(8, dtype=np.int8)
    only[5] = 1
    assert nearest_action(codes[0], codes, only) == 5
    assert nearest_action(codes[3], codes, np.zeros(8, dtype=np.int8)) == 3  # nothing allowed: unmasked


def test_losses_match_hand_computation() -> None:
    emb, emb_hat = torch.zeros(2, 3), torch.ones(2, 3)
    con, con_hat = torch.zeros(2, 1), torch.full((2, 1), 2.0)
    assert float(reconstruction_loss(emb_hat, emb, con_hat, con, 0.25)) == pytest.approx(0.25 * 1 + 0.75 * 4)
    zeros = torch.zeros(4, 1)
    assert float(discriminator_loss(zeros, zeros, 0.5)) == pytest.approx(np.log(2))
    big = torch.full((4, 1), 20.0)  # D says "prior" for everything: codes are wrongly judged, prior rightly
    assert float(discriminator_loss(big, big, 0.5)) == pytest.approx(0.5 * 20.0, rel=1e-4)
    assert float(encoder_adversarial_loss(big)) == pytest.approx(0.0, abs=1e-6)
    assert float(encoder_adversarial_loss(zeros)) == pytest.approx(np.log(2))


def test_time_ranges_map_u_onto_the_chosen_actions_range() -> None:
    r = TimeMap(4, (4.0, 8.0), (0.0, 10.0))
    assert r.to_time(4, -1.0) == 4.0 and r.to_time(7, 1.0) == 8.0  # a_dis >= m observes
    assert r.to_time(0, -1.0) == 0.0 and r.to_time(3, 0.0) == 5.0  # a_dis < m charges
    assert r.to_time(5, 3.0) == 8.0  # clipped
    for a, t in ((1, 2.5), (6, 5.5)):
        assert r.to_time(a, r.to_unit(a, t)) == pytest.approx(t)


def _data(seed: int = 0, size: int = 600):
    env = JointEnv(deployments=load_deployments("SA1", "train")[:10])
    return env, collect_random_transitions(env, size, np.random.default_rng(seed), seed)


def test_random_transitions_are_valid_uniform_actions() -> None:
    env, data = _data()
    assert data.obs.shape == (600, 78) and data.a_dis.shape == (600,)
    assert float(data.u.min()) >= -1.0 and float(data.u.max()) <= 1.0
    assert set(np.unique(data.a_dis)) <= set(range(8)) and len(np.unique(data.a_dis)) >= 6
    # each stored action was allowed by the mask of the stored state: replay the first episode
    obs, info = env.reset(seed=0)
    for i in range(5):
        assert np.array_equal(obs, data.obs[i]) and info["action_mask"][data.a_dis[i]] == 1
        ranges = TimeMap.from_params(env.m, env.parallel.deployments[0].params)
        obs, _, term, trunc, info = env.step(
            (int(data.a_dis[i]), np.array([ranges.to_time(int(data.a_dis[i]), float(data.u[i]))], np.float32))
        )
        if term or trunc:
            break


@pytest.mark.parametrize("variant", ["full", "no_ml"])
def test_pretraining_learns_and_mutual_learning_moves_the_table(variant: str) -> None:
    _, data = _data()
    cfg = HaDMCConfig(variant=variant, decoder_hidden=(64, 64), pretrain_batch_size=256)
    gens = make_generators(0)
    dec = build_decoder(cfg, 78, 4, gens.torch)
    table0 = dec.table.weight.detach().clone()
    trainer = DecoderTrainer(dec, cfg, gens.torch, torch.device("cpu"))
    first = trainer.fit(data, 1, gens.numpy)
    last = trainer.fit(data, 150, gens.numpy)
    assert last["losses/decoder_l1"] < 0.5 * first["losses/decoder_l1"]
    moved = not torch.equal(table0, dec.table.weight.detach())
    assert moved == (variant == "full")
    trainer.fix_latent_bounds(data)
    assert bool((dec.latent_high > dec.latent_low).all())
    ends = dec.x_to_code(torch.stack([-torch.ones(14), torch.ones(14)]))
    assert torch.allclose(ends[0], dec.latent_low) and torch.allclose(ends[1], dec.latent_high)


def test_decoder_trainer_refuses_the_aae_ablation() -> None:
    cfg = HaDMCConfig(variant="no_aae")
    with pytest.raises(ValueError, match="AAE"):
        DecoderTrainer(
            build_decoder(cfg, 78, 4, torch.Generator()), cfg, torch.Generator(), torch.device("cpu")
        )


def test_agent_actions_obey_the_mask_and_ranges() -> None:
    env, _ = _data(size=10)
    cfg = HaDMCConfig(hidden=(32, 32), decoder_hidden=(32, 32))
    agent = HaDMCAgent(
        cfg,
        78,
        TimeMap.from_params(4, env.parallel.deployments[0].params),
        make_generators(1),
        torch.device("cpu"),
    )
    obs, info = env.reset(seed=1)
    for _ in range(200):
        (a_dis, t), latent = agent.explore(obs, info["action_mask"])
        assert info["action_mask"][a_dis] == 1 and latent.shape == (20,) and np.abs(latent).max() <= 1.0
        assert (4.0 <= t[0] <= 8.0) if a_dis >= 4 else (0.0 <= t[0] <= 10.0)
        obs, _, term, trunc, info = env.step((a_dis, t))
        if term or trunc:
            obs, info = env.reset()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("hadmc")
    result = train_hadmc("SA1", HaDMCConfig(**TINY), 0, out, device="cpu", progress=False)
    return out, result


def test_training_writes_logs_checkpoints_and_a_policy(trained) -> None:
    out, result = trained
    assert result.state.steps == 900 and result.state.updates == 300 - 32 + 1
    for name in ("checkpoint.pt", "policy.pt", "policy_last.pt", "metrics.csv", "config.json"):
        assert (out / name).is_file(), name
    keys = {line.split(",")[1] for line in (out / "metrics.csv").read_text().splitlines()[1:]}
    assert {
        "charts/episodic_return",
        "charts/objective",
        "losses/critic",
        "losses/actor",
        "eval/objective",
    } <= keys
    assert all(k.startswith(("charts/", "losses/", "eval/")) for k in keys)
    assert "losses/decoder_l1" in (out / "pretrain" / "metrics.csv").read_text()
    assert list((out / "tb").iterdir())
    assert (out / "policy.pt").stat().st_size < (out / "checkpoint.pt").stat().st_size


def test_same_seed_same_policy_other_seed_other_policy(trained, tmp_path) -> None:
    out, _ = trained
    again = train_hadmc("SA1", HaDMCConfig(**TINY), 0, tmp_path / "a", device="cpu", progress=False)
    other = train_hadmc("SA1", HaDMCConfig(**TINY), 1, tmp_path / "b", device="cpu", progress=False)
    w0 = HaDMCPolicy(out / "policy_last.pt").actor.state_dict()
    w1 = HaDMCPolicy(again.policy_path.with_name("policy_last.pt")).actor.state_dict()
    w2 = HaDMCPolicy(other.policy_path.with_name("policy_last.pt")).actor.state_dict()
    assert all(torch.equal(w0[k], w1[k]) for k in w0)
    assert not all(torch.equal(w0[k], w2[k]) for k in w0)


def test_trained_policy_plays_the_parallel_env_and_replays(trained) -> None:
    out, _ = trained
    policy = make_policy("full", "SA1", str(out / "policy.pt"))
    for d in load_deployments("SA1", "test")[:5]:
        rec = run_episode(policy, d)
        assert rec.stages and replay_stages(d, rec.stages) == rec.metrics


def test_policy_refuses_wrong_scenario_or_variant(trained) -> None:
    out, _ = trained
    with pytest.raises(CheckpointError, match="SA1"):
        HaDMCPolicy(out / "policy.pt", "SA4")
    HaDMCPolicy(out / "policy.pt", "SR1")  # same sizes: allowed
    with pytest.raises(CheckpointError, match="HaDMC-ML"):
        make_policy("no_ml", "SA1", str(out / "policy.pt"))
    with pytest.raises(CheckpointError, match="hadmc-run"):
        HaDMCPolicy(out / "checkpoint.pt")


def test_an_existing_run_needs_resume_and_a_matching_config(trained) -> None:
    out, _ = trained
    with pytest.raises(ConfigError, match="--resume"):
        train_hadmc("SA1", HaDMCConfig(**TINY), 0, out, device="cpu", progress=False)
    with pytest.raises(CheckpointError, match="lr"):
        train_hadmc(
            "SA1", HaDMCConfig(**{**TINY, "lr": 1e-3}), 0, out, device="cpu", resume=True, progress=False
        )
    with pytest.raises(CheckpointError, match="seed"):
        train_hadmc("SA1", HaDMCConfig(**TINY), 5, out, device="cpu", resume=True, progress=False)


def test_aae_ablation_trains_without_pretraining(tmp_path) -> None:
    cfg = HaDMCConfig(**{**TINY, "variant": "no_aae", "total_steps": 100, "eval_every": 100})
    result = train_hadmc("SA1", cfg, 0, tmp_path, device="cpu", progress=False)
    assert result.state.steps == 100 and not (tmp_path / "pretrain").exists()
    policy = make_policy("no_aae", "SA1", str(result.policy_path))
    assert policy.decoder.aae is None and policy.actor.x_dim == 1


def test_competitors_are_registered_as_learned(tmp_path, monkeypatch) -> None:
    import hadmc.competitor

    for name in VARIANT_NAMES.values():
        comp = COMPETITORS[name]
        assert comp.kind == "learned" and comp.train is not None and comp.reference_checkpoint is not None
    monkeypatch.setattr(hadmc.competitor, "CHECKPOINT_DIR", tmp_path)  # as if none were shipped
    with pytest.raises(CheckpointError, match="no reference checkpoint"):
        make_policy("full", "SA2", None)


def test_cli_train_rejects_an_untrainable_competitor(tmp_path, capsys) -> None:
    assert cli.main(["train", "GRD", "--scenario", "SA1", "--out", str(tmp_path)]) == 2
    assert "not trainable" in capsys.readouterr().err


def test_cli_train_set_overrides_config_fields_and_names_unknown_ones(tmp_path, capsys) -> None:
    import json

    out = tmp_path / "run"
    argv = ["train", "HaDMC", "--scenario", "SA1", "--budget", "smoke", "--out", str(out), "--no-progress"]
    sets = ["--set", "exploration_noise=0.2", "--set", "kappa1=4", "--set", "hidden=[48,48]"]
    assert cli.main([*argv, *sets]) == 0
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert (cfg["exploration_noise"], cfg["kappa1"], cfg["hidden"]) == (0.2, 4, [48, 48])
    assert HaDMCPolicy(out / "policy.pt", "SA1").actor.z_dim == 4
    other = tmp_path / "other"
    assert cli.main(["train", "HaDMC", "--scenario", "SA1", "--out", str(other), "--set", "bogus=1"]) == 2
    assert "bogus" in capsys.readouterr().err and not other.exists()  # nothing written
    for owned in ("total_steps=100", 'variant="aae"'):
        assert cli.main(["train", "HaDMC", "--scenario", "SA1", "--out", str(other), "--set", owned]) == 2
        name = owned.split("=")[0]
        assert f"--set {name}: {cli.OWNED_FIELDS[name]}" in capsys.readouterr().err
        assert not other.exists()
    with pytest.raises(SystemExit):
        cli.main(["train", "HaDMC", "--scenario", "SA1", "--out", str(other), "--set", "kappa1"])
    assert "FIELD=VALUE" in capsys.readouterr().err


def test_cli_train_gives_hadmc_every_core_by_default_and_the_other_learners_one(
    tmp_path, monkeypatch
) -> None:
    import baselines.common.device as device
    import hadmc.trainer

    class Started(Exception):
        pass

    seen: list[int] = []

    def record(*args, threads: int, **kwargs):  # noqa: ANN002, ANN003, ANN202
        seen.append(threads)
        raise Started

    monkeypatch.setattr(device, "machine_cores", lambda: 7)
    monkeypatch.setattr(hadmc.trainer, "train_hadmc", record)
    argv = ["train", "HaDMC-ML", "--scenario", "SA1", "--budget", "smoke", "--out", str(tmp_path / "a")]
    for extra in ([], ["--threads", "1"]):
        with pytest.raises(Started):
            cli.main([*argv, *extra])
    monkeypatch.setattr(device, "set_torch_threads", lambda threads: record(threads=threads))
    with pytest.raises(Started):
        cli.main(["train", "DQN", "--scenario", "SA1", "--budget", "smoke", "--out", str(tmp_path / "b")])
    assert seen == [7, 1, 1]


def test_frequency_variance() -> None:
    assert frequency_variance(np.array([0, 1, 2, 3]), 4) == 0.0
    assert frequency_variance(np.array([0, 0, 0, 0]), 2) == pytest.approx(0.25)


def test_latent_study_grid(tmp_path) -> None:
    base = dataclasses.replace(
        HaDMCConfig(),
        pretrain_buffer_size=400,
        pretrain_steps=5,
        pretrain_batch_size=64,
        decoder_hidden=(16, 16),
        eval_deployments=3,
    )
    study = latent_study("SA1", [1, 6], [1, 3], base, samples=2000, progress=False)
    assert study.table_variance.shape == (2, 2) and (study.table_variance >= 0).all()
    # kappa1 = 1 squeezes 8 actions onto a line: some are never chosen, so it is less even than kappa1 = 6
    assert study.table_variance[0].mean() > study.table_variance[1].mean()
    study.to_csv(tmp_path / "s.csv")
    study.plot(tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 1000
    rows = [line.split(",") for line in (tmp_path / "s.csv").read_text().splitlines()[1:]]
    assert len(rows) == 4
    assert [float(v) for v in rows[0][2:]] == [study.table_variance[0, 0], study.aae_variance[0, 0]]
    with pytest.raises(ConfigError, match="kappa1"):
        latent_study("SA1", [], [1], base)


def test_cli_int_range_list() -> None:
    assert cli.int_range_list("1-3,6") == [1, 2, 3, 6]
    with pytest.raises(Exception, match="positive integers"):
        cli.int_range_list("0-2")


def test_cli_latent_study_writes_csv_and_heatmaps(tmp_path, capsys) -> None:
    argv = [
        "latent-study",
        "--scenario",
        "SA1",
        "--kappa1",
        "2,6",
        "--kappa2",
        "3",
        "--pretrain-steps",
        "3",
        "--pretrain-buffer",
        "300",
        "--samples",
        "500",
        "--out",
        str(tmp_path),
        "--no-progress",
    ]
    assert cli.main(argv) == 0
    assert (tmp_path / "latent_study.png").is_file()
    assert (tmp_path / "latent_study.csv").read_text().splitlines()[
        0
    ] == "kappa1,kappa2,table_variance,aae_variance"
    assert "lowest table variance" in capsys.readouterr().out


class _Staller:
    """Flies to c3 once, then "charges" a full battery there at every stage (what HaDMC learned)."""

    def explore(self, obs, mask):
        return (3, np.array([10.0], dtype=np.float32)), np.zeros(2, dtype=np.float32)

    def greedy(self, obs, mask):
        return 3, np.array([10.0], dtype=np.float32)

    def update(self, replay):
        return {}


@pytest.mark.parametrize("variant", ["full", "no_aae"])
def test_a_run_on_two_threads_repeats_the_one_thread_run_bit_for_bit(tmp_path, variant: str) -> None:
    """Why ``dcmarl train`` may give HaDMC every core: its numbers do not depend on the thread count."""
    cfg = HaDMCConfig(**{**TINY, "variant": variant})
    runs = [
        train_hadmc("SA1", cfg, 0, tmp_path / f"t{n}", device="cpu", progress=False, threads=n)
        for n in (1, 2)
    ]
    torch.set_num_threads(1)
    one, two = (HaDMCPolicy(r.policy_path.with_name("policy_last.pt")) for r in runs)
    for a, b in ((one.actor, two.actor), (one.decoder, two.decoder)):
        sa, sb = a.state_dict(), b.state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert (tmp_path / "t1" / "metrics.csv").read_text().count("\n") > 5


def test_every_shipped_reference_checkpoint_is_its_variants_cpu_config() -> None:
    """The shipped files are the registered method at the reference budget, nothing else."""
    import hadmc.competitor as hc
    from drone_charger_marl.constants import SCENARIOS
    from leaderboard.competitors import REFERENCE_BUDGET, get_budget

    budget = get_budget(REFERENCE_BUDGET)
    shipped = 0
    for variant in VARIANT_NAMES:
        expected = budget_config(budget.name, budget.env_steps, variant)
        for scenario in SCENARIOS:
            path = hc.reference_checkpoint(variant, scenario)
            if path is not None:
                assert HaDMCPolicy(path, scenario).cfg == expected, path
                shipped += 1
    assert shipped >= 8  # HaDMC ships all eight scenarios
