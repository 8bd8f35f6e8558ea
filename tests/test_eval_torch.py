"""The torch controllers of marl.eval: a shared actuator-level policy runs on any number
of cables, a centralised policy only on its own, and both load from files."""

from pathlib import Path

import pytest
import torch

from marl.eval import ActuatorPolicy, CentralPolicy, IncompatibleRobotError, controller_from_spec, evaluate


def actuator_module():
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(6, 16), torch.nn.Tanh(), torch.nn.Linear(16, 1), torch.nn.Tanh())


def central_module(n_cables=4, dof=2):
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(4 * dof + n_cables, 32), torch.nn.Tanh(), torch.nn.Linear(32, n_cables), torch.nn.Tanh())


def test_one_actuator_policy_drives_4_8_and_12_cables():
    policy = ActuatorPolicy(actuator_module(), name="shared")
    summary = evaluate(["pid", policy], ["cdpr4", "cdpr8", "cdpr12"], "spiral", max_cycles=30, progress=False)
    shared = summary[summary["controller"] == "shared"]
    assert list(shared["n_cables"]) == [4, 8, 12]
    assert (shared["steps"] > 0).all()


def test_actuator_policy_actions_are_the_module_applied_per_cable():
    from marl.eval import ObservationBatch

    module = actuator_module()
    policy = ActuatorPolicy(module)
    observation = torch.rand(1, 8, 6).numpy() * 2 - 1
    batch = ObservationBatch(observation, observation[:, 0], *([observation[..., 0]] * 4), observation[:, 0, :3])
    with torch.no_grad():
        expected = module(torch.from_numpy(observation)).numpy()[..., 0]
    assert policy.act(batch) == pytest.approx(expected, abs=1e-6)


def test_central_policy_refuses_a_robot_with_another_number_of_cables():
    policy = CentralPolicy(central_module(), name="central4")
    assert (policy.n_cables, policy.dof) == (4, 2)  # inferred from the Linear layers
    summary = evaluate(policy, "cdpr4", "cardioid", max_cycles=20, progress=False)
    assert summary["steps"].iloc[0] == 20
    with pytest.raises(IncompatibleRobotError, match=r"central4 is a centralised policy for 4 cables.*'cdpr8' has 8 cables"):
        evaluate(policy, "cdpr8", "cardioid", progress=False)
    recorded = evaluate(policy, ["cdpr4", "cdpr12"], "cardioid", max_cycles=20, on_incompatible="record", progress=False)
    assert list(recorded["status"]) == ["completed", "incompatible"]


def test_a_module_that_is_no_centralised_policy_is_rejected():
    with pytest.raises(ValueError, match="not a centralised policy"):
        CentralPolicy(torch.nn.Linear(7, 4))


def test_policies_load_from_files(tmp_path):
    exported = tmp_path / "actuator.pt2"
    cables = torch.export.Dim("cables", min=4, max=64)
    program = torch.export.export(actuator_module(), (torch.zeros(1, 4, 6),), dynamic_shapes=({1: cables},))
    torch.export.save(program, str(exported))
    pickled = tmp_path / "central.pt"
    torch.save(central_module(), pickled)
    actuator = controller_from_spec(f"multi=actuator:{exported}")
    # A pickled module runs code when loaded: refused unless trusted explicitly.
    with pytest.raises(ValueError, match="--trust-pickle"):
        controller_from_spec(f"central:{pickled}")
    central = controller_from_spec(f"central:{pickled}", trust_pickle=True)
    assert isinstance(actuator, ActuatorPolicy) and actuator.name == "multi"
    assert isinstance(central, CentralPolicy) and central.name == "central" and central.n_cables == 4
    summary = evaluate([actuator, central], "cdpr4", "insect", max_cycles=15, progress=False)
    assert (summary["steps"] == 15).all()
    summary = evaluate(actuator, "cdpr12", "insect", max_cycles=15, progress=False)
    assert (summary["steps"] == 15).all()
    with pytest.raises(ValueError, match="does not exist"):
        controller_from_spec(f"actuator:{tmp_path / 'missing.pt'}")


def test_crafted_pickles_never_run(tmp_path):
    """A file whose unpickling would run code, a truncated checkpoint and a foreign file
    are refused with one clear line, and nothing inside them runs."""
    import pickle

    marker = tmp_path / "ran"

    class Exploit:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    crafted = tmp_path / "crafted.pt"
    crafted.write_bytes(pickle.dumps(Exploit()))
    shipped = Path(__file__).resolve().parents[1] / "policies" / "cdpr4_actuator.pt"
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(shipped.read_bytes()[:1000])
    foreign = tmp_path / "README.md"
    foreign.write_text("# not a policy")
    for path in (crafted, truncated, foreign):
        for kind in ("actuator", "central"):
            with pytest.raises(ValueError, match="neither a marl policy checkpoint nor a torch.export archive"):
                controller_from_spec(f"{kind}:{path}")
    assert not marker.exists()


SHIPPED_POLICIES = sorted((Path(__file__).resolve().parents[1] / "policies").glob("*.pt"))


@pytest.mark.parametrize("path", SHIPPED_POLICIES, ids=lambda p: p.stem)
def test_every_shipped_policy_loads_and_drives_8_cables(path):
    """Each file in policies/ loads as an actuator policy, on the layout it records, and
    runs zero-shot on an 8-cable robot without ending early."""
    controller = controller_from_spec(f"actuator:{path}")
    summary = evaluate([controller], ["cdpr8"], "cardioid", max_cycles=50, progress=False)
    assert summary["steps"].tolist() == [50]
    assert not summary["terminated"].any()
    assert summary["error_mean_m"].iloc[0] < 0.05
