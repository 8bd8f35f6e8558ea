"""marl.train: every algorithm trains for a few thousand frames with finite losses and
writes checkpoints that load back to the same policy; runs resume; mismatched
checkpoints and settings are refused with messages that name what is wrong."""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

import marl
from marl.train import (
    PolicyMismatchError,
    check_compatible,
    env_overrides,
    load_config,
    load_policy,
    parse_overrides,
    save_policy,
    train,
)


def rows(run):
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


def smoke(algo, policy="actuator", **overrides):
    return load_config(algo, "smoke", {"policy": policy, **overrides})


def module_outputs(module, observation):
    with torch.no_grad():
        return module(torch.as_tensor(observation)).numpy()


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "ppo"])
def test_smoke_training_has_finite_losses_and_a_checkpoint_that_round_trips(tmp_path, algo):
    result = train(smoke(algo), tmp_path / algo, progress=False)
    assert result.frames >= 2048
    log = rows(tmp_path / algo)
    learned = [r for r in log if r["loss_actor"] != ""]
    assert learned, "no iteration learned"
    for r in learned:
        assert math.isfinite(float(r["loss_actor"])) and math.isfinite(float(r["loss_critic"]))
    assert any(r["val_error_mean_m"] != "" for r in log), "no validation ran"
    assert (tmp_path / algo / "tb").is_dir()

    policy = load_policy(result.final_checkpoint)
    assert policy.kind == "actuator"
    meta = policy.metadata
    assert meta["robot"]["name"] == "cdpr4" and meta["training"]["algo"] == algo and meta["training"]["seed"] == 0
    assert meta["observation"]["layout"] == ["L_t-3", "L_t-2", "L_t-1", "L_t", "L_target_t", "I_t"]
    # The file holds only tensors and plain values.
    torch.load(result.final_checkpoint, weights_only=True)
    # One network for every cable: the loaded policy runs unchanged on 4 and 12 cables.
    for n in (4, 12):
        observation = np.random.default_rng(n).uniform(-1, 1, size=(3, n, 6)).astype(np.float32)
        actions = module_outputs(policy.module, observation)
        assert actions.shape == (3, n, 1) and np.all(np.abs(actions) <= 1)
    # Saving the loaded module again gives the same outputs after another load.
    again = load_policy(save_policy(tmp_path / "again.pt", policy.module, meta))
    observation = np.random.default_rng(0).uniform(-1, 1, size=(5, 4, 6)).astype(np.float32)
    np.testing.assert_array_equal(module_outputs(again.module, observation), module_outputs(policy.module, observation))


ANTICIPATION = ["L_t-3", "L_t-2", "L_t-1", "L_t", "L_target_t", "I_t", "L_target_t-1"]
LAYOUTS = {"anticipation": ANTICIPATION, "incremental": [*ANTICIPATION, "u_t-1"], "integral": [*ANTICIPATION, "E_t"]}


@pytest.mark.parametrize("layout", list(LAYOUTS))
@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "ppo"])
def test_other_layouts_train_and_are_recorded(tmp_path, algo, layout):
    config = smoke(algo, total_frames=1024, env_overrides={"observation": {"layout": layout}})
    result = train(config, tmp_path / algo, progress=False)
    policy = load_policy(result.final_checkpoint)
    dim = len(LAYOUTS[layout])
    assert policy.metadata["observation"]["layout"] == LAYOUTS[layout]
    assert policy.metadata["observation"]["dim"] == dim
    assert env_overrides(policy)["observation"]["layout"] == layout
    observation = np.random.default_rng(1).uniform(-1, 1, size=(2, 8, dim)).astype(np.float32)
    assert module_outputs(policy.module, observation).shape == (2, 8, 1)


def test_policy_refuses_the_other_observation_layout(tmp_path):
    from marl.eval import IncompatibleRobotError, evaluate

    config = smoke("ppo", total_frames=512, validation_every=100, env_overrides={"observation": {"layout": "anticipation"}})
    policy = load_policy(train(config, tmp_path / "run", progress=False).final_checkpoint)
    with pytest.raises(PolicyMismatchError, match="observation layout 'thesis'.*the policy reads 'anticipation'"):
        check_compatible(policy, marl.Robot("cdpr8"))
    check_compatible(policy, marl.Robot("cdpr8", **env_overrides(policy)))
    controller = policy.controller(name="anticipating")
    with pytest.raises(IncompatibleRobotError, match="reads the 'anticipation' observation layout"):
        controller.reset(marl.Robot("cdpr4"))
    # The harness builds the robots in the layout each controller reads, the PID's beside it.
    summary = evaluate([controller, marl.eval.PIDController()], "cdpr8", "cardioid", max_cycles=20, progress=False)
    assert list(summary["status"]) == ["completed", "completed"]
    # A thesis-layout policy is refused by an anticipation robot the same way.
    thesis = load_policy(train(smoke("ppo", total_frames=512, validation_every=100), tmp_path / "thesis", progress=False).final_checkpoint)
    with pytest.raises(PolicyMismatchError, match="observation layout 'anticipation'.*the policy reads 'thesis'"):
        check_compatible(thesis, marl.Robot("cdpr4", observation={"layout": "anticipation"}))
    # ... and a layout that extends the policy's is refused too, not cut to its prefix.
    with pytest.raises(PolicyMismatchError, match="observation layout 'incremental'.*the policy reads 'anticipation'"):
        check_compatible(policy, marl.Robot("cdpr4", observation={"layout": "incremental"}))


def test_integral_policy_records_its_integral_scale(tmp_path):
    overrides = {"observation": {"layout": "integral", "integral_scale": 0.02}}
    policy = load_policy(train(smoke("ppo", total_frames=512, validation_every=100, env_overrides=overrides),
                               tmp_path / "run", progress=False).final_checkpoint)
    assert policy.metadata["observation"]["integral_scale"] == 0.02
    assert env_overrides(policy)["observation"]["integral_scale"] == 0.02
    check_compatible(policy, marl.Robot("cdpr12", **env_overrides(policy)))
    with pytest.raises(PolicyMismatchError, match=r"integral_scale 0.01 m s \(trained with 0.02 m s\)"):
        check_compatible(policy, marl.Robot("cdpr12", observation={"layout": "integral"}))


def test_same_seed_same_run(tmp_path):
    train(smoke("ppo"), tmp_path / "a", progress=False)
    train(smoke("ppo"), tmp_path / "b", progress=False)
    keep = ("frames", "episodes", "episode_return", "loss_actor", "loss_critic", "val_error_mean_m")
    assert [{k: r[k] for k in keep} for r in rows(tmp_path / "a")] == [{k: r[k] for k in keep} for r in rows(tmp_path / "b")]


def test_final_validation_is_logged(tmp_path):
    # 3 iterations, validated every 2: the last row holds the final policy's validation.
    result = train(smoke("ppo", total_frames=3 * 512, validation_every=2), tmp_path / "run", progress=False)
    logged = rows(tmp_path / "run")
    assert [bool(r["val_error_mean_m"]) for r in logged] == [False, True, True]
    assert float(logged[-1]["val_error_mean_m"]) == result.final_validation_error_m
    assert load_policy(result.final_checkpoint).metadata["training"]["validation"]["error_mean_m"] == result.final_validation_error_m


def test_centralised_policy_trains_and_refuses_other_robots(tmp_path):
    result = train(smoke("ppo", policy="central"), tmp_path / "central", progress=False)
    policy = load_policy(result.final_checkpoint)
    assert policy.kind == "central"
    check_compatible(policy, marl.Robot("cdpr4", **env_overrides(policy)))
    with pytest.raises(PolicyMismatchError, match="8 cables"):
        check_compatible(policy, marl.Robot("cdpr8", **env_overrides(policy)))
    summary = marl.eval.evaluate(policy.controller(name="central"), ["cdpr4", "cdpr8"], "spiral", max_cycles=20,
                                 progress=False, on_incompatible="record")
    assert summary.set_index("robot").loc["cdpr4", "steps"] == 20
    assert summary.set_index("robot").loc["cdpr8", "status"] == "incompatible"


def test_resume_continues_without_losing_finished_iterations(tmp_path):
    run = tmp_path / "run"
    train(smoke("ddpg", total_frames=1024), run, progress=False)
    first = rows(run)
    assert [int(r["iteration"]) for r in first] == [1, 2, 3, 4]
    with pytest.raises(FileExistsError, match="resume"):
        train(smoke("ddpg", total_frames=2048), run, progress=False)
    result = train(smoke("ddpg", total_frames=2048), run, resume=True, progress=False)
    log = rows(run)
    assert [int(r["iteration"]) for r in log] == list(range(1, 9))
    assert log[:4] == first
    assert result.frames == 2048
    # The warm-up is not repeated: the restored replay buffer lets every new batch learn.
    assert all(r["loss_actor"] != "" for r in log[4:])
    with pytest.raises(ValueError, match="changed: \\['actor_lr'\\]"):
        train(smoke("ddpg", total_frames=4096, actor_lr=1e-3), run, resume=True, progress=False)


def test_init_from_starts_with_an_earlier_runs_networks(tmp_path):
    """A fine-tuning run starts from the earlier run's last networks (its first policy
    equals the earlier final one, whatever its own seed), not from its optimiser or
    counters; a run whose networks do not fit is refused before anything is written."""
    earlier = train(smoke("ppo", total_frames=1024), tmp_path / "earlier", progress=False)
    tuned = smoke("ppo", total_frames=512, seed=7, init_from=str(tmp_path / "earlier"), actor_lr=1e-12, critic_lr=1e-12,
                  env_overrides={"reward": {"alpha": [1.0, 0.0, 0.01, 0.5]}})
    result = train(tuned, tmp_path / "tuned", progress=False)
    assert result.frames == 512
    observation = np.random.default_rng(0).uniform(-1, 1, (5, 4, 6)).astype(np.float32)
    before = module_outputs(load_policy(earlier.final_checkpoint).module, observation)
    after = module_outputs(load_policy(result.final_checkpoint).module, observation)
    np.testing.assert_allclose(after, before, atol=1e-6)
    fresh = module_outputs(load_policy(train(smoke("ppo", total_frames=512, seed=7), tmp_path / "fresh", progress=False).final_checkpoint).module, observation)
    assert not np.allclose(fresh, before, atol=1e-3)
    with pytest.raises(ValueError, match=r"init_from: .*hidden_units \(.*\)"):
        train(smoke("ppo", total_frames=512, hidden_units=16, init_from=str(tmp_path / "earlier")), tmp_path / "wide", progress=False)
    # The same shapes, inputs that mean something else: refused as a policy is on such a robot.
    with pytest.raises(ValueError, match=r"init_from: .*length_scale 4.0 m \(trained with 8.0 m\); speed_limit 25.0 rps"):
        train(smoke("ppo", total_frames=512, init_from=str(tmp_path / "earlier"),
                    env_overrides={"observation": {"length_scale": 4.0}, "speed_limit": 25.0}), tmp_path / "rescaled", progress=False)
    with pytest.raises(FileNotFoundError, match="init_from"):
        train(smoke("ppo", total_frames=512, init_from=str(tmp_path / "none")), tmp_path / "lost", progress=False)
    assert not any((tmp_path / name).exists() for name in ("wide", "rescaled", "lost"))


def test_init_from_moves_the_shared_networks_to_another_robot(tmp_path):
    """The shared per-cable networks fit any robot (fine-tuning a cdpr4 run on cdpr8);
    a centralised policy, whose network sees every cable, is refused."""
    train(smoke("ppo", total_frames=512, validation_every=100), tmp_path / "cdpr4", progress=False)
    result = train(smoke("ppo", total_frames=512, robot="cdpr8", init_from=str(tmp_path / "cdpr4"), validation_every=100),
                   tmp_path / "cdpr8", progress=False)
    assert load_policy(result.final_checkpoint).metadata["robot"]["name"] == "cdpr8"
    train(smoke("ppo", "central", total_frames=512, validation_every=100), tmp_path / "central4", progress=False)
    with pytest.raises(ValueError, match=r"init_from: .*robot \('cdpr4' there, 'cdpr8' here"):
        train(smoke("ppo", "central", total_frames=512, robot="cdpr8", init_from=str(tmp_path / "central4")),
              tmp_path / "central8", progress=False)


def test_robust_narrow_preset_is_the_shipped_robust_recipe():
    """PPO's robust_narrow preset resolves to the settings the shipped robust policy's seeds
    were trained with (policies/README.md: the robust preset and these overrides)."""
    recipe = parse_overrides([
        "total_frames=2400000", "critic_warmup_frames=163840", "validation_trajectory=[spiral,noisy_fixed]",
        "env_overrides.randomize.mass=[0.5,2.0]", "env_overrides.randomize.torque_constant_scale=[0.98,1.02]",
        "env_overrides.randomize.speed_gain_scale=[0.95,1.05]",
    ])
    robust = load_config("ppo", "robust", recipe).to_dict()
    narrow = load_config("ppo", "robust_narrow").to_dict()
    assert {k: (v, narrow[k]) for k, v in robust.items() if v != narrow[k]} == {"preset": ("robust", "robust_narrow")}


def test_average_policies_script_writes_the_mean_of_the_weights(tmp_path):
    """scripts/average_policies.py: every weight the mean of the inputs', metadata naming
    them and no validation score; another network refused, naming the setting."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("average_policies", Path(__file__).parents[1] / "scripts" / "average_policies.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    paths = [train(smoke("ppo", total_frames=512, seed=seed, validation_every=100), tmp_path / f"s{seed}", progress=False).final_checkpoint
             for seed in (0, 1)]
    module, metadata = script.average(paths)
    written = load_policy(save_policy(tmp_path / "mean.pt", module, metadata))
    inputs = [load_policy(path).module.state_dict() for path in paths]
    for key, value in written.module.state_dict().items():
        torch.testing.assert_close(value, (inputs[0][key] + inputs[1][key]) / 2)
    assert not torch.equal(inputs[0][key], inputs[1][key])
    assert written.metadata["training"] == {"algo": "ppo", "preset": "smoke", "average_of": [str(p) for p in paths]}
    narrow = train(smoke("ppo", total_frames=512, hidden_units=16, validation_every=100), tmp_path / "narrow", progress=False)
    with pytest.raises(SystemExit, match=r"narrow.*differs .* in its 'network' settings"):
        script.average([paths[0], narrow.final_checkpoint])


@pytest.mark.parametrize("algo", ["ppo", "td3"])
def test_init_from_a_checkpoint_starts_with_its_actor(tmp_path, algo):
    """A policy checkpoint (best.pt, a shipped file) gives a run its actor, and the target
    actor where there is one, with fresh critics; a checkpoint of another network shape
    or observation layout is refused naming the setting, before anything is written."""
    from marl.train.algorithms import make_algorithm
    from marl.train.trainer import _init_networks, make_training_env

    earlier = train(smoke(algo, total_frames=1024, validation_every=100), tmp_path / "earlier", progress=False)
    shutil.rmtree(tmp_path / "earlier" / "resume")  # only the file is left, as for a shipped policy
    observation = np.random.default_rng(0).uniform(-1, 1, (5, 4, 6)).astype(np.float32)
    before = module_outputs(load_policy(earlier.final_checkpoint).module, observation)
    config = smoke(algo, total_frames=2048, seed=7, init_from=str(earlier.final_checkpoint), critic_warmup_frames=10**9,
                   validation_every=100)
    env = make_training_env(config)
    algorithm = make_algorithm(config, env.base_env)
    critics = ("critic_network_params", "qvalue_network_params", "target_qvalue_network_params")  # PPO's, TD3's
    fresh_critic = {k: v.clone() for k, v in algorithm.loss.state_dict().items() if k.startswith(critics)}
    assert fresh_critic
    _init_networks(config, algorithm, env.base_env.robot)
    np.testing.assert_array_equal(module_outputs(algorithm.deploy_module(), observation), before)
    loss = algorithm.loss.state_dict()
    assert all(torch.equal(loss[k], v) for k, v in fresh_critic.items())  # the critics are not the earlier run's
    targets = [k for k in loss if k.startswith("target_actor_network_params")]
    assert (algo == "td3") == bool(targets)
    assert all(torch.equal(loss[k], loss[k.replace("target_", "", 1)]) for k in targets)
    held = train(config, tmp_path / "held", progress=False)  # the actor is held through the warm-up
    np.testing.assert_array_equal(module_outputs(load_policy(held.final_checkpoint).module, observation), before)
    with pytest.raises(ValueError, match=r"init_from: the policy .* does not fit this run: hidden_units \(32 there, 16 here\)"):
        train(smoke(algo, hidden_units=16, init_from=str(earlier.final_checkpoint)), tmp_path / "narrow", progress=False)
    with pytest.raises(ValueError, match=r"init_from: .*observation layout 'anticipation'.*the policy reads 'thesis'"):
        train(smoke(algo, init_from=str(earlier.final_checkpoint), env_overrides={"observation": {"layout": "anticipation"}}),
              tmp_path / "layout", progress=False)
    with pytest.raises(ValueError, match=r"init_from: .*current_range \[0.5, 6.0\] A \(trained with \[0.3, 6.0\] A\)"):
        train(smoke(algo, init_from=str(earlier.final_checkpoint), env_overrides={"observation": {"current_range": [0.5, 6.0]}}),
              tmp_path / "range", progress=False)
    assert not any((tmp_path / name).exists() for name in ("narrow", "layout", "range"))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_critic_warmup_holds_the_actor(tmp_path, algo):
    """While critic_warmup_frames last only the critics learn: a fine-tuning run that
    never leaves them ends with the earlier run's actor (and another critic); without
    the warm-up the actor moves. Bad values are refused naming the setting."""
    with pytest.raises(ValueError, match="critic_warmup_frames: must be an integer >= 0"):
        smoke(algo, critic_warmup_frames=-1)
    earlier = train(smoke(algo, total_frames=1024, validation_every=100), tmp_path / "earlier", progress=False)
    observation = np.random.default_rng(0).uniform(-1, 1, (5, 4, 6)).astype(np.float32)
    before = module_outputs(load_policy(earlier.final_checkpoint).module, observation)

    def tuned(name, warmup):
        config = smoke(algo, total_frames=2048, init_from=str(tmp_path / "earlier"), critic_warmup_frames=warmup,
                       validation_every=100)
        result = train(config, tmp_path / name, progress=False)
        return module_outputs(load_policy(result.final_checkpoint).module, observation), result.out

    held, held_run = tuned("held", 10**9)
    moved, _ = tuned("moved", 0)
    np.testing.assert_array_equal(held, before)
    assert not np.allclose(moved, before, atol=1e-6)
    critic = lambda run: {k: v for k, v in torch.load(next((run / "resume").glob("iteration_*")) / "state.pt",
                                                     weights_only=True)["algorithm"]["loss"].items() if "critic" in k or "qvalue" in k}
    first, second = critic(tmp_path / "earlier"), critic(held_run)
    assert any(not torch.equal(first[k], second[k]) for k in first)


def test_fixed_log_std_holds_the_exploration_noise(tmp_path):
    """PPO with fixed_log_std explores with exactly that std through a fine-tuning run
    (set after init_from's networks load; the earlier run learned its own) while its mean
    learns; other algorithms and bad values are refused naming the setting."""
    with pytest.raises(ValueError, match="fixed_log_std: only PPO"):
        smoke("sac", fixed_log_std=-4.0)
    with pytest.raises(ValueError, match="fixed_log_std: must be a finite number"):
        smoke("ppo", fixed_log_std=float("nan"))
    earlier = train(smoke("ppo", total_frames=1024, validation_every=100), tmp_path / "earlier", progress=False)
    result = train(smoke("ppo", total_frames=1024, init_from=str(tmp_path / "earlier"), fixed_log_std=-4.5,
                         validation_every=100), tmp_path / "held", progress=False)
    observation = np.random.default_rng(0).uniform(-1, 1, (5, 4, 6)).astype(np.float32)
    before = module_outputs(load_policy(earlier.final_checkpoint).module, observation)
    assert not np.allclose(module_outputs(load_policy(result.final_checkpoint).module, observation), before, atol=1e-6)
    log_std = lambda run: [v for k, v in torch.load(next((run / "resume").glob("iteration_*")) / "state.pt",
                                                    weights_only=True)["algorithm"]["loss"].items() if k.endswith("log_std")]
    assert [float(v) for v in log_std(result.out)] == [-4.5]
    assert float(log_std(tmp_path / "earlier")[0]) != -4.5
    assert all(math.isfinite(float(r["loss_actor"])) for r in rows(result.out))


def test_validation_can_run_under_a_cable_failure(tmp_path):
    """validation_fault validates (and ranks best.pt) with the failure in effect; a bad
    condition is refused naming the setting."""
    with pytest.raises(ValueError, match="validation_fault: .*unknown kind 'snap'"):
        smoke("ppo", validation_fault="cable_3:snap@2.0")
    intact = train(smoke("ppo", robot="cdpr8", total_frames=512, validation_every=1), tmp_path / "intact", progress=False)
    broken = train(smoke("ppo", robot="cdpr8", total_frames=512, validation_every=1, validation_fault="cable_3:break@0.01"),
                   tmp_path / "broken", progress=False)
    assert broken.best_validation_error_m != intact.best_validation_error_m


def test_validation_over_several_failures_ranks_by_their_mean():
    """A list of validation_fault conditions validates once per condition and scores
    their mean; an empty list or a non-string is refused naming the setting."""
    from marl.train import validate_controller

    pid = marl.eval.PIDController()
    single = [validate_controller(pid, smoke("ppo", robot="cdpr8", validation_fault=f, validation_j_max=12))
              for f in ("cable_0:break@1.0", "cable_5:break@1.0")]
    both = validate_controller(pid, smoke("ppo", robot="cdpr8", validation_j_max=12,
                                          validation_fault=["cable_0:break@1.0", "cable_5:break@1.0"]))
    assert single[0]["score"] != single[1]["score"]
    assert both["score"] == pytest.approx((single[0]["score"] + single[1]["score"]) / 2)
    assert both["error_median_m"] == pytest.approx((single[0]["error_median_m"] + single[1]["error_median_m"]) / 2)
    for bad in ([], [3]):
        with pytest.raises(ValueError, match="validation_fault: one condition or a non-empty list"):
            smoke("ppo", validation_fault=bad)


def test_validation_over_several_paths_ranks_by_their_mean():
    """A list of validation trajectories validates once per path and scores their mean;
    an unknown path or an empty list is refused naming the setting."""
    from marl.train import validate_controller

    pid = marl.eval.PIDController()
    single = [validate_controller(pid, smoke("ppo", validation_trajectory=t, validation_j_max=2)) for t in ("spiral", "cardioid")]
    both = validate_controller(pid, smoke("ppo", validation_trajectory=["spiral", "cardioid"], validation_j_max=2))
    assert single[0]["score"] != single[1]["score"]
    assert both["score"] == pytest.approx((single[0]["score"] + single[1]["score"]) / 2)
    with pytest.raises(ValueError, match="validation_trajectory: unknown trajectory 'spirale'"):
        smoke("ppo", validation_trajectory=["spiral", "spirale"])
    with pytest.raises(ValueError, match="validation_trajectory: one trajectory or a non-empty list"):
        smoke("ppo", validation_trajectory=[])


def test_validation_can_rank_on_current_too():
    """validation_current_weight adds weight x mean current to the score (and nothing to
    the errors); a negative weight is refused naming the setting."""
    from marl.train import validate_controller

    pid = marl.eval.PIDController()
    plain = validate_controller(pid, smoke("ppo", validation_j_max=2))
    weighted = validate_controller(pid, smoke("ppo", validation_j_max=2, validation_current_weight=0.01))
    assert plain["current_mean_a"] > 0 and weighted["error_mean_m"] == plain["error_mean_m"]
    assert weighted["score"] == pytest.approx(plain["score"] + 0.01 * plain["current_mean_a"])
    with pytest.raises(ValueError, match="validation_current_weight: must be >= 0"):
        smoke("ppo", validation_current_weight=-1.0)


FAULTS_EARLY = {"faults": {"scheduled": [{"cable": 2, "kind": "break", "time": 0.05}]}}


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "ppo"])
def test_broken_cables_give_the_losses_nothing(algo):
    """With failures in the training env, what a broken cable observes, does and is paid
    from the step it breaks in changes no loss (no gradient from dead cables); PPO's
    advantages still bootstrap from the cable's final observation at the break, so
    there it is what comes after the break step that must not count."""
    from marl.train.algorithms import ALIVE_AFTER, GROUP, make_algorithm
    from marl.train.trainer import make_training_env

    config = smoke(algo, robot="cdpr8", env_overrides=FAULTS_EARLY)
    assert config.trains_with_faults and "faults" not in config.validation_overrides()
    torch.manual_seed(0)
    env = make_training_env(config)
    algorithm = make_algorithm(config, env)
    env.set_seed(0)
    with torch.no_grad():
        batch = env.rollout(20, algorithm.collection_policy, break_when_any_done=False)
    alive_after = batch.get(ALIVE_AFTER)
    assert not alive_after[:, :, 2].all() and alive_after[:, :, [0, 1, 3]].all()

    def losses(data):
        data = data.clone()
        torch.manual_seed(1)
        if algorithm.off_policy:
            out = algorithm.loss(data.reshape(-1))
        else:
            algorithm.update(data, learn=False)  # writes the advantages it learns from (no step)
            out = algorithm.loss(data.reshape(-1))
        return {key: float(value.detach()) for key, value in out.items() if key.startswith("loss_")}

    dead = ~alive_after if algorithm.off_policy else ~batch.get((GROUP, "mask"))
    scrambled = batch.clone()
    generator = torch.Generator().manual_seed(2)
    for key in [(GROUP, "observation"), (GROUP, "action"), ("next", GROUP, "observation"), ("next", GROUP, "reward")]:
        value = scrambled.get(key)
        noise = torch.rand(value.shape, generator=generator) * 2 - 1
        which = dead if algorithm.off_policy or key[-1] != "reward" else ~batch.get((GROUP, "mask"))
        scrambled.set(key, torch.where(which.unsqueeze(-1), noise, value))
    assert losses(scrambled) == losses(batch)
    # Without the mask the same scrambling would show: the test can fail.
    algorithm.masked = False
    algorithm.loss.loss_mask_key = "auto"
    assert losses(scrambled) != losses(batch)


def test_resume_after_a_kill_drops_rows_after_the_last_save(tmp_path):
    """A kill between two saves leaves metrics rows the resume state does not count, and
    a kill during a save leaves a partial folder: the resumed run continues from the last
    complete save, with those rows dropped (none repeated) and the partial folder ignored."""
    run = tmp_path / "run"
    train(smoke("ppo", total_frames=2048, checkpoint_every=2), run, progress=False)
    saved = rows(run)
    assert (run / "resume" / "latest").read_text().strip() == "iteration_4"
    # As if the process died after logging iterations 5 and 6, and while saving after 6.
    with open(run / "metrics.csv", "a", newline="") as f:
        for iteration in (5, 6):
            f.write(f"{iteration},{iteration * 512},1.0,0,,,,,,\r\n")
    (run / "resume" / "iteration_6.partial").mkdir()
    (run / "resume" / "iteration_6.partial" / "state.pt").write_bytes(b"truncated")
    result = train(smoke("ppo", total_frames=4096, checkpoint_every=2), run, resume=True, progress=False)
    log = rows(run)
    assert [int(r["iteration"]) for r in log] == list(range(1, 9))
    assert log[:4] == saved and log[4]["wall_s"] != "1.0"
    assert result.iterations == 8
    assert sorted(p.name for p in (run / "resume").iterdir()) == ["iteration_8", "latest"]


def test_resume_state_loads_without_unpickling_code(tmp_path):
    run = tmp_path / "run"
    train(smoke("ddpg", total_frames=512), run, progress=False)
    latest = run / "resume" / (run / "resume" / "latest").read_text().strip()
    state = torch.load(latest / "state.pt", weights_only=True)
    assert state["counters"]["iteration"] == 2


def test_a_saved_state_of_other_networks_is_refused(tmp_path):
    """torchrl's losses load a state with other parameter names silently (keeping their own
    weights): resume and init_from refuse it instead, naming the folder and the entries."""
    run = tmp_path / "run"
    train(smoke("ppo", total_frames=512), run, progress=False)
    path = run / "resume" / (run / "resume" / "latest").read_text().strip() / "state.pt"
    state = torch.load(path, weights_only=True)
    loss = state["algorithm"]["loss"]
    name = next(key for key in loss if key.startswith("actor_network_params.module.0.module.1."))
    loss[name.replace("module.0.module.1.", "module.0.module.1.module.0.params.")] = loss.pop(name)
    torch.save(state, path)
    with pytest.raises(ValueError, match=r"resume/iteration_\d+: the saved networks do not fit this version's \(missing \['actor_network_params"):
        train(smoke("ppo", total_frames=1024), run, resume=True, progress=False)
    with pytest.raises(ValueError, match="another version of marl"):
        train(smoke("ppo", total_frames=512, init_from=str(run)), tmp_path / "tuned", progress=False)
    assert not (tmp_path / "tuned").exists()


def test_mismatched_checkpoints_are_refused(tmp_path):
    result = train(smoke("ppo", total_frames=512, validation_every=100), tmp_path / "run", progress=False)
    blob = torch.load(result.final_checkpoint, weights_only=True)

    other_layout = dict(blob, metadata={**blob["metadata"], "observation": {**blob["metadata"]["observation"], "layout": ["L_t", "I_t"]}})
    torch.save(other_layout, tmp_path / "layout.pt")
    with pytest.raises(PolicyMismatchError, match="expects observations"):
        load_policy(tmp_path / "layout.pt")

    bigger = dict(blob, metadata={**blob["metadata"], "network": {**blob["metadata"]["network"], "hidden_units": 64}})
    torch.save(bigger, tmp_path / "shape.pt")
    with pytest.raises(PolicyMismatchError, match="do not fit the network"):
        load_policy(tmp_path / "shape.pt")

    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    with pytest.raises(PolicyMismatchError, match="not a marl-policy-v1 checkpoint"):
        load_policy(tmp_path / "foreign.pt")

    policy = load_policy(result.final_checkpoint)
    with pytest.raises(PolicyMismatchError, match="length_scale 4.0 m"):
        check_compatible(policy, marl.Robot("cdpr12", observation={"length_scale": 4.0}))
    check_compatible(policy, marl.Robot("cdpr12", **env_overrides(policy)))


def test_configuration_errors_name_the_setting():
    with pytest.raises(ValueError, match="unknown training settings \\['actor_learning_rate'\\]"):
        load_config("ddpg", "fast", {"actor_learning_rate": 1e-3})
    with pytest.raises(ValueError, match="gamma: must lie in \\[0, 1\\]"):
        load_config("sac", "fast", {"gamma": 1.5})
    with pytest.raises(ValueError, match="preset: .* no preset 'huge'"):
        load_config("ppo", "huge")
    with pytest.raises(ValueError, match="frames_per_batch .* multiple of num_envs"):
        load_config("ppo", "smoke", {"num_envs": 3})
    with pytest.raises(ValueError, match="reward_mode: the centralised policy"):
        load_config("ppo", "smoke", {"policy": "central", "reward_mode": "individual"})
    assert parse_overrides(["actor_lr=3e-4", "env_overrides.reward.alpha=[1, 0, 0, 0]"]) == {
        "actor_lr": 3e-4,
        "env_overrides": {"reward": {"alpha": [1, 0, 0, 0]}},
    }
    with pytest.raises(ValueError, match="key=value"):
        parse_overrides(["actor_lr"])
    with pytest.raises(ValueError, match="policy_delay: must be a positive integer"):
        load_config("td3", "fast", {"policy_delay": 0})
    with pytest.raises(ValueError, match="target_noise: must be >= 0"):
        load_config("td3", "fast", {"target_noise": -0.1})
    with pytest.raises(ValueError, match="collector: choose one of direct, process, ray, got 'mpi'"):
        load_config("ppo", "smoke", {"collector": "mpi"})
    with pytest.raises(ValueError, match="workers: the direct collector"):
        load_config("ppo", "smoke", {"workers": 2})
    with pytest.raises(ValueError, match=r"num_envs \(16\) must be a multiple of workers \(3\)"):
        load_config("ppo", "smoke", {"collector": "process", "workers": 3})


@pytest.mark.parametrize("algo", ["ddpg", "sac", "ppo"])
def test_thesis_presets_hold_the_thesis_hyperparameters(algo):
    """Tables 4.2-4.4 of the thesis, as the `thesis` preset."""
    config = load_config(algo, "thesis")
    expected = {
        "ddpg": {"actor_lr": 2e-5, "critic_lr": 4e-5, "tau": 5e-4, "batch_size": 128, "exploration_std": 0.033},
        "sac": {"actor_lr": 3e-4, "critic_lr": 3e-4, "tau": 5e-4, "batch_size": 128, "alpha": 0.01},
        "ppo": {"actor_lr": 2e-5, "critic_lr": 1e-5, "minibatch_size": 50, "epochs": 4, "init_log_std": -1.3,
                "gae_lambda": 0.95},
    }[algo]
    for key, value in expected.items():
        assert getattr(config, key) == pytest.approx(value), key
    assert (config.gamma, config.hidden_layers, config.hidden_units) == (0.99, 2, 128)


def test_run_folder_records_the_resolved_configuration(tmp_path):
    config = smoke("sac", total_frames=512, validation_every=100, seed=3)
    train(config, tmp_path / "run", progress=False)
    saved = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())
    assert saved == config.to_dict()


def test_evaluate_cli_runs_a_training_checkpoint(tmp_path, capsys):
    from marl.cli import main

    result = train(smoke("ppo", total_frames=512, validation_every=100), tmp_path / "run", progress=False)
    code = main(["evaluate", "--controller", f"mine=actuator:{result.final_checkpoint}", "--robot", "cdpr4", "cdpr8",
                 "--trajectory", "cardioid", "--max-cycles", "20", "--out", str(tmp_path / "eval"), "--no-plots", "--quiet"])
    assert code == 0
    code = main(["evaluate", "--controller", f"central:{result.final_checkpoint}", "--robot", "cdpr4",
                 "--trajectory", "cardioid", "--max-cycles", "20", "--out", str(tmp_path / "eval2"), "--quiet"])
    assert code == 2
    assert "holds a policy of kind 'actuator'" in capsys.readouterr().err


@pytest.mark.parametrize("algo", ["ppo", "td3"])
@pytest.mark.parametrize("residual_gain", [0.0, 0.8])
def test_deployed_policy_is_the_trained_actor(algo, residual_gain):
    """The checkpoint's plain module computes tanh of the training actor's first output,
    residual base law included."""
    from marl.torchrl import CDPREnv
    from marl.train.algorithms import GROUP, make_algorithm

    config = smoke(algo, residual_gain=residual_gain)
    env = CDPREnv("cdpr4", num_envs=3, seed=0)
    algorithm = make_algorithm(config, env)
    td = env.reset()
    td[GROUP, "observation"] = torch.rand(3, 4, 6) * 0.2 - 0.1  # errors large enough for the base law to matter
    with torch.no_grad():
        first = algorithm.actor_body(td.clone())[GROUP, "loc" if algo == "ppo" else "param"][..., :1]
        deployed = algorithm.deploy_module()(td[GROUP, "observation"])
    torch.testing.assert_close(deployed, torch.tanh(first))
    if residual_gain:
        features = algorithm.features.module(td[GROUP, "observation"])
        base = torch.tanh(residual_gain * features[..., :1])
        assert not torch.allclose(deployed, torch.tanh(first - residual_gain * features[..., :1]))
        assert torch.corrcoef(torch.stack([deployed.flatten(), base.flatten()]))[0, 1] > 0.5


def test_td3_resume_keeps_the_actor_delay_phase(tmp_path):
    from marl.torchrl import CDPREnv
    from marl.train.algorithms import make_algorithm

    env = CDPREnv("cdpr4", num_envs=2, seed=0)
    algorithm = make_algorithm(smoke("td3"), env)
    algorithm._critic_steps = 7
    again = make_algorithm(smoke("td3"), env)
    again.load_state_dict(algorithm.state_dict())
    assert again._critic_steps == 7


def test_presets_ship_inside_the_package():
    """A non-editable install has the presets: they live in the package, not the source tree."""
    from marl.train.config import ALGORITHMS, CONFIG_DIR, PRESETS

    assert CONFIG_DIR.is_relative_to(Path(marl.__file__).parent)
    for algo in ALGORITHMS:
        assert (CONFIG_DIR / f"{algo}.yaml").is_file()
    assert "robust" in PRESETS and "robust_narrow" in PRESETS
    assert load_config("ppo", "faults").trains_with_faults


def test_progress_bar_ends_at_its_total(tmp_path, capsys):
    """The collector runs whole batches: the bar's total is what it collects, not the
    requested frames it overshoots (600 requested, 3 batches of 256 collected)."""
    result = train(smoke("ppo", total_frames=600, frames_per_batch=256), tmp_path / "run", progress=True)
    assert result.frames == 768
    last = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    assert "100%" in last and "768/768" in last, last


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_process_collection_trains_reproducibly(tmp_path, algo):
    """Two worker processes, each stepping half of the envs: the run learns from their
    frames, and the same seed and worker count give the same run."""
    config = smoke(algo, collector="process", workers=2)
    runs = [train(config, tmp_path / f"run{i}", progress=False) for i in range(2)]
    assert runs[0].frames == runs[1].frames >= config.total_frames
    logs = [_metrics_without_wall_time(tmp_path / f"run{i}" / "metrics.csv") for i in range(2)]
    assert logs[0] == logs[1]
    assert any(row["loss_critic"] not in ("", "nan") and math.isfinite(float(row["loss_critic"])) for row in logs[0])


def _metrics_without_wall_time(path):
    """A metrics.csv without its wall-clock column."""
    with open(path) as file:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(file)]


def test_recurrent_policy_trains_deploys_and_evaluates_with_its_memory(tmp_path):
    """A GRU per cable (``recurrent_units``) on the thesis layout: the run writes a
    checkpoint whose module carries its state, runs on 4 and 12 cables, and the harness
    runs it (resetting its memory at every run)."""
    from marl.eval import evaluate

    result = train(smoke("ppo", recurrent_units=8), tmp_path / "run", progress=False)
    policy = load_policy(result.final_checkpoint)
    assert policy.metadata["network"]["recurrent_units"] == 8
    assert policy.metadata["observation"]["layout"] == ["L_t-3", "L_t-2", "L_t-1", "L_t", "L_target_t", "I_t"]
    for n in (4, 12):
        observation = torch.as_tensor(np.random.default_rng(n).uniform(-1, 1, size=(3, n, 6)).astype(np.float32))
        state = policy.module.initial_state(observation)
        with torch.no_grad():
            first, state = policy.module(observation, state)
            second, _ = policy.module(observation, state)
        assert first.shape == (3, n, 1) and state.shape == (3, n, 8)
        assert not torch.equal(first, second), "the same observation after another gives the same action: no memory"
    controller = policy.controller(name="gru")
    assert not controller.stateless
    runs = [evaluate([controller], "cdpr8", "cardioid", max_cycles=15, progress=False) for _ in range(2)]
    assert list(runs[0]["status"]) == ["completed"]
    # Each run starts from zeros: a second evaluation repeats the first.
    assert runs[0]["error_mean_m"].tolist() == runs[1]["error_mean_m"].tolist()


@pytest.mark.parametrize("workers", [1, 2])
def test_recurrent_losses_unroll_what_the_collector_ran(workers):
    """The losses' unrolled actor reproduces, step for step, the outputs the collector
    computed one step at a time (its state carried by the env, reset where ``is_init``),
    and the deployed module reproduces them too: in one process and with two process
    workers, whose envs carry their own states."""
    from marl.train.algorithms import GROUP, IS_INIT, OBS, RECURRENT_STATE, make_algorithm
    from marl.train.trainer import make_collector, make_training_env

    parallel = {"collector": "process", "workers": workers} if workers > 1 else {}
    config = smoke("ppo", recurrent_units=8, num_envs=4, frames_per_batch=4 * 30, max_cycles=12, **parallel)
    env = make_training_env(config)
    algorithm = make_algorithm(config, env)
    collector = make_collector(config, env, algorithm.collection_policy, config.frames_per_batch, None)
    batch = next(iter(collector))
    collector.shutdown()
    starts = batch[IS_INIT].squeeze(-1)
    assert starts[:, 0].all() and starts.sum() >= 8, "episodes of 12 steps must restart within 30"
    assert batch[RECURRENT_STATE][starts].abs().max() == 0
    # The state each step starts from is the one the step before left (within an episode).
    carried = batch["next", *RECURRENT_STATE][:, :-1] == batch[RECURRENT_STATE][:, 1:]
    assert carried.all(dim=(-1, -2))[~starts[:, 1:]].all()
    collected = batch[GROUP, "loc"].clone()
    actor = algorithm.actor_body.module
    actor.sequences = True
    with torch.no_grad():
        unrolled = algorithm.actor_body(batch.clone())[GROUP, "loc"]
    actor.sequences = False
    torch.testing.assert_close(unrolled, collected)
    module = algorithm.deploy_module()
    with torch.no_grad():
        state = None
        for t in range(batch.shape[1]):
            observation = batch[OBS][:, t]
            if state is None or starts[:, t].any():
                fresh = module.initial_state(observation)
                state = fresh if state is None else torch.where(starts[:, t, None, None], fresh, state)
            action, state = module(observation, state)
            torch.testing.assert_close(action, torch.tanh(collected[:, t]))
    assert set(algorithm.update(batch)) >= {"loss_objective", "loss_critic"}


def test_recurrent_settings_are_checked():
    with pytest.raises(ValueError, match="recurrent_units: must be an integer >= 0"):
        load_config("ppo", "smoke", {"recurrent_units": -1})
    with pytest.raises(ValueError, match="recurrent_units: a recurrent policy is PPO's actuator policy"):
        load_config("sac", "smoke", {"recurrent_units": 8})
    with pytest.raises(ValueError, match="recurrent_units: a recurrent policy is PPO's actuator policy"):
        load_config("ppo", "smoke", {"recurrent_units": 8, "residual_gain": 0.8})
