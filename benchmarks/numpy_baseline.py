"""The ideal CDPR model vectorised over a batch with plain numpy: the baseline a user would
write instead of ``marl.make_batch``. It exists only to be measured against the core
(``benchmarks/throughput.py``); marl itself never computes physics in Python.

It follows the core's equations (docs/model.md) for the ``spiral`` trajectory and the
collaborative reward: current saturation (eq. 3.4-3.6), ``substeps`` linearly implicit
trapezoidal sub-steps per control step with one 3x3 solve per env (``np.linalg.solve``),
cable lengths, winding speeds and currents, the per-cable observation of eq. 5.2 with
clipped Gaussian noise, the collaborative reward (eq. 3.11), termination outside the
workspace and truncation after ``max_cycles`` steps. It does not compute the centralised
observation and state the core also produces, and resets every env at once (they run in
lockstep on the same path). Resets start from the core's static hold (one QP solved by
``Robot.static_tensions``, as a user would).
"""

from __future__ import annotations

import numpy as np

import marl


class NumpyBatch:
    """``num_envs`` copies of ``robot`` following its spiral, stepped with numpy."""

    def __init__(self, robot: marl.Robot, num_envs: int, max_cycles: int = 1000, seed: int = 0, noise: bool = True):
        cfg = robot.config
        self.robot, self.num_envs, self.max_cycles = robot, num_envs, max_cycles
        self.n = robot.n_cables
        axes = [0, 2] if robot.dof == 2 else [0, 1, 2]
        embed = lambda rows: np.insert(rows, 1, 0.0, axis=-1) if robot.dof == 2 else np.asarray(rows)  # noqa: E731
        self.axes = axes
        self.pivots = embed(robot.anchors) - embed(robot.attachments)  # (n, 3)
        self.weight = np.array([0.0, 0.0, -robot.mass * robot.gravity])
        self.tension_per_amp = robot.torque_constant / robot.drum_radius
        self.beta = 1.0 / (2 * np.pi * robot.drum_radius)
        self.c = self.tension_per_amp * robot.speed_gain
        self.h = robot.dt / robot.substeps
        self.workspace = embed(robot.workspace)
        self.path = embed(robot.trajectory_path("spiral"))
        self.steps_in_path = len(self.path) - 1
        observation = cfg["observation"]
        self.noise_std = observation["noise_std"] if noise else 0.0
        self.noise_truncation = observation["noise_truncation"]
        alpha = np.asarray(cfg["reward"]["alpha"], dtype=float)
        self.reward_weights = -cfg["reward"]["scale"] * alpha / alpha.sum()
        start = self.path[0]
        hold_tension = robot.static_tensions(start[axes])
        self.hold_speed = hold_tension / self.tension_per_amp / robot.speed_gain
        self.start = start
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> np.ndarray:
        envs = self.num_envs
        self.position = np.tile(self.start, (envs, 1))
        self.velocity = np.zeros((envs, 3))
        self.set_speed = np.tile(self.hold_speed, (envs, 1))
        self.t = 0
        self.target = np.tile(self.path[0], (envs, 1))
        self._measure()
        self.history = np.repeat(self.length[:, :, None], 4, axis=2)  # L_{t-3..t}
        self.position_error = np.linalg.norm(self.target - self.position, axis=1)
        return self._observe()

    def _directions(self, x: np.ndarray):
        cable = self.pivots[None, :, :] - x[:, None, :]  # (N, n, 3)
        length = np.linalg.norm(cable, axis=2)
        return cable / length[:, :, None], length

    def _measure(self) -> None:
        unit, self.length = self._directions(self.position)
        self.target_length = np.linalg.norm(self.pivots[None] - self.target[:, None], axis=2)
        self.winding = self.beta * np.einsum("eki,ei->ek", unit, self.velocity)
        self.current = self.robot.speed_gain * (self.set_speed - self.winding)

    def _observe(self) -> np.ndarray:
        scale = self.robot.length_scale
        lo, hi = self.robot.current_range
        lengths = (self.history / scale - 0.5) * 2
        target = (self.target_length / scale - 0.5) * 2
        current = ((self.current - lo) / (hi - lo) - 0.5) * 2
        obs = np.concatenate([lengths, target[..., None], current[..., None]], axis=2)
        obs = np.clip(obs, -1.0, 1.0)
        if self.noise_std > 0:
            noise = np.clip(self.rng.normal(0.0, self.noise_std, obs.shape), -self.noise_truncation, self.noise_truncation)
            obs = np.clip(obs + noise, -1.0, 1.0)
        return obs.astype(np.float32)

    def step(self, actions: np.ndarray):
        robot = self.robot
        a = np.clip(actions.astype(np.float64), -1.0, 1.0)
        requested = a * robot.speed_limit
        i_min, i_max = robot.current_limits
        current = robot.speed_gain * (requested - self.winding)
        clipped = np.clip(current, i_min, i_max)
        applied = np.where(clipped == current, requested, clipped / robot.speed_gain + self.winding)
        self.set_speed = applied
        previous_error = self.position_error
        h, m = self.h, robot.mass
        eye = np.eye(3)
        for _ in range(robot.substeps):
            x, v = self.position, self.velocity
            unit, _ = self._directions(x + 0.5 * h * v)
            taut = (applied - self.beta * np.einsum("eki,ei->ek", unit, v)) > 0.0
            pull = np.where(taut, applied, 0.0)
            b = self.weight + self.c * np.einsum("ek,eki->ei", pull, unit)
            taut_unit = unit * taut[:, :, None]
            half_d = (0.5 * h * self.c * self.beta) * np.einsum("eki,ekj->eij", taut_unit, unit)
            lhs = m * eye + half_d
            rhs = m * v - np.einsum("eij,ej->ei", half_d, v) + h * b
            v_new = np.linalg.solve(lhs, rhs[:, :, None])[:, :, 0]
            self.position = x + 0.5 * h * (v + v_new)
            self.velocity = v_new
        self.t += 1
        self.target = np.tile(self.path[min(self.t, self.steps_in_path)], (self.num_envs, 1))
        self._measure()
        self.history = np.concatenate([self.history[:, :, 1:], self.length[:, :, None]], axis=2)
        obs = self._observe()
        self.position_error = np.linalg.norm(self.target - self.position, axis=1)
        # Collaborative reward (eq. 3.11), normalised as the core does.
        scale = robot.length_scale
        i_lo, i_hi = robot.current_limits
        terms = np.stack(
            [
                np.minimum(self.position_error / scale, 1.0),
                np.clip((self.position_error - previous_error) / scale, -1.0, 1.0),
                np.clip((self.current - i_lo) / (i_hi - i_lo), 0.0, 1.0).mean(axis=1),
                np.minimum(np.abs(a - applied / robot.speed_limit) * 0.5, 1.0).mean(axis=1),
            ],
            axis=1,
        )
        reward = np.repeat((terms @ self.reward_weights)[:, None], self.n, axis=1)
        lo, hi = self.workspace
        inside = np.all((self.position >= lo) & (self.position <= hi), axis=1) & np.isfinite(self.position).all(axis=1)
        terminated = ~inside
        truncated = inside & (self.t >= min(self.max_cycles, self.steps_in_path))
        if self.t >= min(self.max_cycles, self.steps_in_path):
            obs = self.reset()  # lockstep: every env ends together
        return obs, reward, terminated, truncated


def agreement(robot_name: str, steps: int = 300, num_envs: int = 3) -> dict[str, float]:
    """Largest differences between this baseline and the core over ``steps`` steps of the
    spiral with the same random actions, observation noise off: end-effector position (m),
    cable length (m), observation (normalised) and reward; and, to show that the robots
    moved, the largest distance of an end effector from its start (``travel_m``)."""
    robot = marl.Robot(robot_name, obs_noise=0.0)
    core = marl.make_batch(robot=robot, num_envs=num_envs, trajectory="spiral", max_cycles=steps, seed=0)
    base = NumpyBatch(robot, num_envs, max_cycles=steps + 1, noise=False)
    obs, infos = core.reset()
    worst = {"ee_position_m": 0.0, "cable_length_m": 0.0, "observation": 0.0, "reward": 0.0, "travel_m": 0.0}
    worst["observation"] = float(np.abs(obs - base._observe()).max())
    rng = np.random.default_rng(1)
    for _ in range(steps - 1):  # the core auto-resets after `steps`
        # Around the hold so that the end effector moves but stays inside the workspace.
        actions = (base.hold_speed / robot.speed_limit + rng.uniform(-0.03, 0.03, (num_envs, robot.n_cables))).astype(
            np.float32
        )
        obs, rewards, _, _, infos = core.step(actions)
        b_obs, b_rewards, _, _ = base.step(actions)
        worst["ee_position_m"] = max(worst["ee_position_m"], float(np.abs(infos["ee_position"] - base.position[:, base.axes]).max()))
        worst["cable_length_m"] = max(worst["cable_length_m"], float(np.abs(infos["cable_length"] - base.length).max()))
        worst["observation"] = max(worst["observation"], float(np.abs(obs - b_obs).max()))
        worst["reward"] = max(worst["reward"], float(np.abs(rewards - b_rewards).max()))
        # How far the end effectors moved: the comparison is of a moving robot.
        worst["travel_m"] = max(worst["travel_m"], float(np.abs(base.position - base.start).max()))
    return worst
