"""The shared per-cable network as torchrl's ``MultiAgentMLP`` (``share_params=True``)
against the plain MLP that ``marl.train`` uses: collection ms per step, in one process,
on the same env with the same weights, alternated 32-step rollouts (benchmarks/RESULTS.md,
"Collection in workers").

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/shared_mlp_ab.py 16 128 256 1024
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch
from torchrl.modules import MultiAgentMLP

from marl.train import load_config, make_algorithm, make_training_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("num_envs", type=int, nargs="+")
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for num_envs in args.num_envs:
        config = load_config("ppo", "fast", {"robot": "cdpr4", "num_envs": num_envs, "collector": "process", "workers": 1})
        env = make_training_env(config, worker=True)
        plain = make_algorithm(config, env.base_env).collection_policy
        multi = copy.deepcopy(plain)
        layers = multi.module[0].module  # features, network, scale head
        net = MultiAgentMLP(
            n_agent_inputs=layers[1][0].in_features, n_agent_outputs=1, n_agents=env.base_env.n_cables,
            centralised=False, share_params=True, depth=config.hidden_layers, num_cells=config.hidden_units,
            activation_class=type(layers[1][1]),
        )
        with torch.no_grad():
            for name, parameter in layers[1].named_parameters():
                net.params.get(tuple(name.split("."))).data.copy_(parameter)
        layers[1] = net
        td = env.reset()
        with torch.no_grad():
            assert torch.equal(multi(td.clone())["cable", "loc"], plain(td.clone())["cable", "loc"])

        def rollout(policy, steps: int = 32) -> float:
            nonlocal td
            start = time.perf_counter()
            with torch.no_grad():
                for _ in range(steps):
                    _, td = env.step_and_maybe_reset(policy(td))
            return (time.perf_counter() - start) / steps * 1e3

        a, b = zip(*[(rollout(multi), rollout(plain)) for _ in range(args.repeats)])
        ma, mb = statistics.median(a), statistics.median(b)
        print(f"{num_envs} envs: MultiAgentMLP {ma:.3f} ms/step, plain MLP {mb:.3f} ms/step, ratio {ma / mb:.2f}")


if __name__ == "__main__":
    main()
