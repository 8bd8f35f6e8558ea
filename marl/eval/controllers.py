"""One interface for every controller the harness compares.

A controller is reset for a robot, then maps an :class:`ObservationBatch` (what the
robot's sensors and the env report at one control step, for a batch of ``B`` envs of
that robot) to normalised actions ``(B, n_cables)`` in [-1, 1]:

    controller.reset(robot, seeds=(0,))
    actions = controller.act(batch)

Implementations: :class:`PIDController` (the thesis's baseline, computed in the Rust
core), :class:`ActuatorPolicy` (one torch module shared by every winch),
:class:`CentralPolicy` (the conventional centralised torch policy) and
:class:`CallableController` (any Python function). torch is imported only when a torch
controller is built or run.
"""

from __future__ import annotations

import importlib
import re
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from marl import _core
from marl.robot import Robot

__all__ = [
    "ActuatorPolicy",
    "CallableController",
    "CentralPolicy",
    "Controller",
    "IncompatibleRobotError",
    "ObservationBatch",
    "PIDController",
    "as_controller",
    "controller_from_spec",
]


class IncompatibleRobotError(ValueError):
    """A controller cannot drive this robot (e.g. a centralised policy built for another
    number of cables)."""


@dataclass(frozen=True)
class ObservationBatch:
    """Everything a controller may use at one control step, for ``B`` envs of one robot
    with ``n`` cables and ``dof`` coordinates ((x, z) planar, (x, y, z) spatial).

    Attributes:
        observation: (B, n, 6) float32, each cable's own observation (thesis eq. 5.2,
            normalised to [-1, 1], observation noise included): L_t-3, L_t-2, L_t-1, L_t,
            L_target,t, I_t. What an actuator-level policy sees.
        central_observation: (B, 4 dof + n) float32, the centralised observation
            (eq. 5.1: X_t, X_t-1, e_t, e_t-1, I_t, normalised, noise included). What the
            conventional policy sees.
        cable_length: (B, n) measured cable lengths, m.
        current: (B, n) measured motor currents, A.
        set_speed: (B, n) set speeds the motors received over the last step, rps.
        winding_speed: (B, n) measured winding speeds, rps (positive when reeling in).
        target_position: (B, dof) the target of this step, m.
        fault_kind: (B, n) each cable's failure (0 none, 1 break, 2 stuck, 3 weak;
            docs/faults.md), or None: what a controller that knows the failures reads.

    The raw measurements (cable lengths, currents, speeds, target) are what the PID
    baseline uses; they are noise-free (the pose-estimation robustness test adds its
    error inside the PID).
    """

    observation: np.ndarray
    central_observation: np.ndarray
    cable_length: np.ndarray
    current: np.ndarray
    set_speed: np.ndarray
    winding_speed: np.ndarray
    target_position: np.ndarray
    fault_kind: np.ndarray | None = None

    @property
    def batch_size(self) -> int:
        return self.observation.shape[0]

    @property
    def n_cables(self) -> int:
        return self.observation.shape[1]


class Controller(ABC):
    """Base class of the controllers the harness runs.

    ``reset`` is called before every episode with the robot (a :class:`marl.Robot`),
    one seed per env of the batch, and the standard deviation of the pose-estimation
    error of the evaluation condition (m; only controllers that estimate the pose,
    ``uses_pose_estimate = True``, apply it). ``act`` returns (B, n) actions in [-1, 1].
    """

    #: Label used in tables, file names and plots.
    name: str = "controller"
    #: Whether the controller estimates the end-effector pose (so that a pose-estimation
    #: error applies to it).
    uses_pose_estimate: bool = False
    #: The ``observation.layout`` the controller reads (``"thesis"``, ``"anticipation"``, ...);
    #: None: any. The harness runs it on robots built with that layout.
    observation_layout: str | None = None
    #: Whether ``act`` depends on nothing but the batch it is given (no state kept from
    #: ``reset`` or earlier calls but what is the same for every run): the harness then steps
    #: every run of the controller together, calling ``act`` once per run and step.
    #: Otherwise (the default) it runs them one after another.
    stateless: bool = False

    @abstractmethod
    def reset(self, robot: Robot, *, seeds: Sequence[int] = (0,), pose_noise_std: float = 0.0) -> None: ...

    @abstractmethod
    def act(self, batch: ObservationBatch) -> np.ndarray: ...

    def describe(self) -> dict[str, Any]:
        """Settings recorded in the evaluation artefacts."""
        return {"type": type(self).__name__}


class PIDController(Controller):
    """The PID baseline of thesis 2.5 (fig. 2.7), computed in the Rust core
    (``rust/cdpr/src/control.rs``): forward kinematics of the cable lengths, PID on the
    position error giving an end-effector speed, the Jacobian mapping it to winding
    speeds, and a QP (Clarabel) adding the smallest correction that keeps every motor
    current within its limits.

    Args:
        name: label in the artefacts.
        **settings: overrides of the shipped settings (``configs/controllers/pid.yaml``):
            ``kp``, ``ki``, ``kd``, ``feedforward``, ``integral_limit``, ``max_speed``,
            ``current_margin``, ``force_weight``, ``pose_noise_std``, ``pose_bias``,
            ``known_faults`` (drop failed cables from the Jacobian and the QP).
            A ``pose_noise_std`` given here wins over the evaluation condition's.

    Raises:
        marl.ConfigError: an unknown setting or an invalid value (named), at ``reset``.

    The evaluation harness does not call ``act``: it runs the same core PIDs inside the
    core's step (``marl._core.BatchGroup``), from :meth:`core_settings`; a subclass that
    overrides ``act`` is run through its ``act``, one run at a time.
    """

    uses_pose_estimate = True

    def __init__(self, name: str = "pid", **settings: Any) -> None:
        self.name = name
        self.settings = dict(settings)
        self.config: dict[str, Any] = _core.pid_config(self.settings or None)  # validates now
        self._cores: list[_core.PidController] = []
        self._dof = 0

    def core_settings(self, pose_noise_std: float = 0.0) -> dict[str, Any] | None:
        """The overrides of the shipped settings a core PID gets under a condition's
        pose-estimation error (None: the shipped settings)."""
        settings = dict(self.settings)
        if pose_noise_std and "pose_noise_std" not in settings:
            settings["pose_noise_std"] = float(pose_noise_std)
        return settings or None

    def reset(self, robot: Robot, *, seeds: Sequence[int] = (0,), pose_noise_std: float = 0.0) -> None:
        settings = self.core_settings(pose_noise_std)
        self._cores = [_core.PidController(robot._core, settings, int(seed)) for seed in seeds]
        self._dof = robot.dof

    def act(self, batch: ObservationBatch) -> np.ndarray:
        if len(self._cores) != batch.batch_size:
            raise ValueError(f"{self.name}: reset for {len(self._cores)} envs, got a batch of {batch.batch_size}")
        return np.stack(
            [
                core.act(
                    batch.cable_length[b],
                    batch.winding_speed[b],
                    batch.target_position[b],
                    None if batch.fault_kind is None else batch.fault_kind[b],
                )
                for b, core in enumerate(self._cores)
            ]
        )

    @property
    def commanded_current(self) -> np.ndarray:
        """(B, n) currents the last command asks for at the measured winding speeds, A."""
        return np.stack([core.commanded_current for core in self._cores])

    @property
    def pose_estimate(self) -> np.ndarray:
        """(B, dof) pose estimates of the last step, m."""
        return np.stack([core.pose_estimate for core in self._cores])

    @property
    def qp_fallbacks(self) -> int:
        """Steps of the current episodes where the QP fell back to per-cable clipping."""
        return sum(core.qp_fallbacks for core in self._cores)

    def describe(self) -> dict[str, Any]:
        return {"type": "PIDController", "settings": self.config}


class CallableController(Controller):
    """Any Python function as a controller.

    With ``per_cable=False`` (default) ``fn(batch)`` receives the whole
    :class:`ObservationBatch` and returns (B, n) actions. With ``per_cable=True``
    ``fn(observation)`` receives the per-cable observations (B, n, 6) and returns
    (B, n, 1) or (B, n): one law shared by every winch. ``fn`` must be a function of what
    it is given (the harness interleaves runs); wrap a law with memory in a
    :class:`Controller` of its own.
    """

    stateless = True

    def __init__(self, fn: Callable[..., Any], *, per_cable: bool = False, name: str | None = None) -> None:
        if not callable(fn):
            raise TypeError(f"CallableController needs a callable, got {type(fn).__name__}")
        self.fn = fn
        self.per_cable = per_cable
        self.name = name or getattr(fn, "__name__", type(fn).__name__)

    def reset(self, robot: Robot, *, seeds: Sequence[int] = (0,), pose_noise_std: float = 0.0) -> None:
        pass

    def act(self, batch: ObservationBatch) -> np.ndarray:
        actions = self.fn(batch.observation if self.per_cable else batch)
        return np.asarray(actions, dtype=np.float64).reshape(batch.batch_size, batch.n_cables)

    def describe(self) -> dict[str, Any]:
        return {"type": "CallableController", "function": repr(self.fn), "per_cable": self.per_cable}


def _torch():
    try:
        import torch
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError("torch controllers need torch: pip install torch") from error
    return torch


def _eval_mode(module: Any) -> Any:
    """The module in eval mode (a loaded torch.export program has no train mode)."""
    try:
        return module.eval()
    except (AttributeError, NotImplementedError):
        return module


def _placement(module: Any) -> tuple[Any, Any]:
    """(device, float dtype) of a torch module's first parameter: where its inputs go."""
    torch = _torch()
    parameter = next(iter(module.parameters()), None) if hasattr(module, "parameters") else None
    device = parameter.device if parameter is not None else "cpu"
    dtype = parameter.dtype if parameter is not None and parameter.is_floating_point() else torch.float32
    return device, dtype


def _run_module(module: Any, inputs: np.ndarray, placement: tuple[Any, Any]) -> np.ndarray:
    """Evaluate a torch module (or a step function of tensors) on a float32 array without
    gradients, its inputs on the module's ``placement`` (:func:`_placement`, looked up once
    per run: walking the module's parameters costs a tenth of a small policy's step)."""
    torch = _torch()
    device, dtype = placement
    with torch.no_grad():
        out = module(torch.as_tensor(inputs, device=device, dtype=dtype))
    return out.detach().to("cpu", torch.float64).numpy()


class ActuatorPolicy(Controller):
    """A shared actuator-level torch policy (the thesis's "multiRL"): one module maps each
    cable's observation [..., d] to its action [..., 1], so the same weights drive 4, 8
    or 12 cables. The module is put in eval mode and run without gradients.
    ``observation_layout`` names the layout the module reads (d = 6 for ``"thesis"``,
    7 for ``"anticipation"``, 8 for ``"incremental"`` and ``"integral"``); a robot of another layout is refused."""

    stateless = True

    def __init__(self, module: Any, *, name: str = "actuator_policy", observation_layout: str | None = None) -> None:
        _torch()
        self.module = _eval_mode(module)
        self.name = name
        self.observation_layout = observation_layout
        self._placement: tuple[Any, Any] | None = None
        #: A recurrent module (``forward(observation, state) -> (action, state)``, with
        #: ``initial_state``; networks.RecurrentActuatorPolicyNet) carries its state from
        #: step to step, from zeros at every reset: one run at a time.
        self.recurrent = callable(getattr(module, "initial_state", None))
        self.stateless = not self.recurrent
        self._state: Any = None

    def reset(self, robot: Robot, *, seeds: Sequence[int] = (0,), pose_noise_std: float = 0.0) -> None:
        if self.observation_layout is not None and robot.observation_layout != self.observation_layout:
            raise IncompatibleRobotError(
                f"{self.name} reads the {self.observation_layout!r} observation layout; robot {robot.name!r} "
                f"produces {robot.observation_layout!r} (build it with observation.layout: {self.observation_layout})"
            )
        self._placement = _placement(self.module)
        self._state = None

    def act(self, batch: ObservationBatch) -> np.ndarray:
        step = self._step_recurrent if self.recurrent else self.module
        out = _run_module(step, batch.observation, self._placement or _placement(self.module))
        if out.shape not in ((batch.batch_size, batch.n_cables, 1), (batch.batch_size, batch.n_cables)):
            raise ValueError(
                f"{self.name}: the module maps observations {batch.observation.shape} to {out.shape}; "
                "an actuator-level policy must map [..., d] to [..., 1]"
            )
        return out.reshape(batch.batch_size, batch.n_cables)

    def _step_recurrent(self, observation: Any) -> Any:
        """The recurrent module on one step's observation tensor, carrying its state
        (zeros at the first step of a run, or when the batch's shape changes)."""
        if self._state is None or self._state.shape[:-1] != observation.shape[:-1]:
            self._state = self.module.initial_state(observation)
        out, self._state = self.module(observation, self._state)
        return out

    def describe(self) -> dict[str, Any]:
        return {"type": "ActuatorPolicy", "module": repr(self.module)}


def _linear_sizes(module: Any) -> tuple[int, int] | None:
    """(inputs of the first, outputs of the last) weight matrix of a module: the sizes of
    a multilayer perceptron (an nn.Module or a loaded torch.export program)."""
    weights = [p for p in module.parameters() if p.ndim == 2] if hasattr(module, "parameters") else []
    if not weights:
        return None
    return int(weights[0].shape[1]), int(weights[-1].shape[0])


class CentralPolicy(Controller):
    """The conventional centralised torch policy (thesis 5.2): the observation of eq. 5.1
    (length 4 dof + n) to n actions. It is tied to one number of cables: ``reset`` on a
    robot with another number raises :class:`IncompatibleRobotError`.

    Args:
        module: maps [..., 4 dof + n] to [..., n].
        n_cables, dof: what the policy was built for; inferred from the module's first and
            last weight matrices when omitted.
    """

    stateless = True

    def __init__(self, module: Any, *, n_cables: int | None = None, dof: int | None = None, name: str = "central_policy") -> None:
        _torch()
        self.module = _eval_mode(module)
        self.name = name
        if n_cables is None or dof is None:
            sizes = _linear_sizes(module)
            if sizes is None:
                raise ValueError(f"{name}: cannot infer the policy's sizes from {type(module).__name__}; pass n_cables= and dof=")
            obs_dim, out_dim = sizes
            n_cables = out_dim if n_cables is None else n_cables
            if dof is None:
                dof, rest = divmod(obs_dim - n_cables, 4)
                if rest or dof not in (2, 3):
                    raise ValueError(
                        f"{name}: a module with {obs_dim} inputs and {out_dim} outputs is not a centralised "
                        f"policy (inputs must be 4 dof + n with dof 2 or 3); pass n_cables= and dof="
                    )
        self.n_cables = int(n_cables)
        self.dof = int(dof)
        self._placement: tuple[Any, Any] | None = None

    def reset(self, robot: Robot, *, seeds: Sequence[int] = (0,), pose_noise_std: float = 0.0) -> None:
        if (robot.n_cables, robot.dof) != (self.n_cables, self.dof):
            raise IncompatibleRobotError(
                f"{self.name} is a centralised policy for {self.n_cables} cables and {self.dof} DOF "
                f"(observation of {4 * self.dof + self.n_cables}, {self.n_cables} actions); robot "
                f"{robot.name!r} has {robot.n_cables} cables and {robot.dof} DOF. A centralised policy "
                "cannot drive another number of cables without retraining; use an actuator-level policy"
            )
        self._placement = _placement(self.module)

    def act(self, batch: ObservationBatch) -> np.ndarray:
        out = _run_module(self.module, batch.central_observation, self._placement or _placement(self.module))
        if out.shape != (batch.batch_size, self.n_cables):
            raise ValueError(f"{self.name}: the module returned shape {out.shape}, expected {(batch.batch_size, self.n_cables)}")
        return out

    def describe(self) -> dict[str, Any]:
        return {"type": "CentralPolicy", "n_cables": self.n_cables, "dof": self.dof, "module": repr(self.module)}


def as_controller(obj: Any, name: str | None = None) -> Controller:
    """A :class:`Controller` from a controller, ``"pid"`` or a callable of the batch."""
    if isinstance(obj, Controller):
        if name:
            obj.name = name
        return obj
    if isinstance(obj, str):
        return controller_from_spec(obj if name is None else f"{name}={obj}")
    if callable(obj):
        return CallableController(obj, name=name)
    raise TypeError(f"cannot use a {type(obj).__name__} as a controller: pass a marl.eval.Controller, 'pid' or a callable")


CONTROLLER_KINDS = ("pid[:SETTINGS]", "pid_ff", "pid_known", "actuator:PATH", "central:PATH", "callable:MODULE:ATTR")
#: The PID kinds of a spec and the settings each stands for.
_PID_KINDS = {"pid": {}, "pid_ff": {"feedforward": 1.0}, "pid_known": {"known_faults": True}}


def controller_from_spec(spec: str, *, trust_pickle: bool = False) -> Controller:
    """A controller from a command-line spec ``[NAME=]KIND``:

    - ``pid``: the PID baseline with the shipped gains;
    - ``pid_ff``: the same PID with the target's velocity fed forward (``feedforward: 1``);
    - ``pid_known``: the PID told which cables failed (``known_faults: true``, docs/faults.md);
    - any of the three followed by ``:KEY=VALUE,...``: with those settings changed
      (``configs/controllers/pid.yaml``; values in YAML, e.g. ``p=pid:ki=0,kd=0`` for a
      proportional law, ``pid:pose_bias=[0.01,0,0]``);
    - ``actuator:PATH``: a policy checkpoint of ``marl train`` (``best.pt``) or a
      ``torch.export`` archive (``.pt2``), shared by every cable; a pickled module
      (``torch.save(module)``) only with ``trust_pickle=True`` (``--trust-pickle``):
      unpickling runs whatever code the file holds;
    - ``central:PATH``: the same for a centralised policy;
    - ``callable:MODULE:ATTR``: ``MODULE.ATTR``, a Controller (instance or class) or a
      function of the :class:`ObservationBatch`.
    """
    # A NAME= prefix holds neither ':' nor '=' (a PID's settings and a path may hold '=').
    name, equals, kind = spec.partition("=")
    if not equals or ":" in name:
        name, kind = "", spec
    head, _, rest = kind.partition(":")
    label = name or None
    if head in _PID_KINDS and (rest or kind == head):
        settings = {**_PID_KINDS[head], **_pid_settings(spec, rest)}
        return PIDController(name=label or head, **settings)
    if head in ("actuator", "central") and rest:
        default = Path(rest).stem
        if _is_policy_checkpoint(rest):
            from marl.train import load_policy

            policy = load_policy(rest)
            if policy.kind != head:
                raise ValueError(f"controller {spec!r}: {rest} holds a policy of kind {policy.kind!r}; write {policy.kind}:{rest}")
            return policy.controller(name=label)
        module = _load_module(rest, trust_pickle=trust_pickle)
        if head == "actuator":
            return ActuatorPolicy(module, name=label or default)
        return CentralPolicy(module, name=label or default)
    if head == "callable" and ":" in rest:
        module_name, _, attr = rest.partition(":")
        try:
            target = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as error:
            raise ValueError(f"controller {spec!r}: cannot import {module_name}:{attr}: {error}") from error
        if isinstance(target, type) and issubclass(target, Controller):
            target = target()
        return as_controller(target, name=label or attr)
    raise ValueError(f"unknown controller {spec!r}; use [NAME=]KIND with KIND one of {', '.join(CONTROLLER_KINDS)}")


def _pid_settings(spec: str, text: str) -> dict[str, Any]:
    """``KEY=VALUE,...`` of a PID spec as settings (values parsed as YAML; the PID
    validates the keys and values, naming the one at fault)."""
    if not text:
        return {}
    import yaml

    try:
        settings = yaml.safe_load("{" + re.sub(r"(^|,)\s*([A-Za-z_]\w*)\s*=", r"\1\2: ", text) + "}")
    except yaml.YAMLError as error:
        raise ValueError(f"controller {spec!r}: cannot read the settings {text!r} as KEY=VALUE,... ({str(error).splitlines()[0]})") from None
    if not isinstance(settings, dict) or any(value is None and key != "pose_bias" for key, value in settings.items()):
        raise ValueError(f"controller {spec!r}: write the settings as KEY=VALUE,... (got {text!r})")
    return settings


def _is_policy_checkpoint(path: str) -> bool:
    """Whether ``path`` is a checkpoint of ``marl train`` (read without running code)."""
    if not Path(path).is_file() or path.endswith(".pt2"):
        return False
    try:
        blob = _torch().load(path, map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 - a pickled module is not loadable this way
        return False
    from marl.train.checkpoint import FORMAT

    return isinstance(blob, dict) and blob.get("format") == FORMAT


def _load_module(path: str, *, trust_pickle: bool) -> Any:
    """A torch module from a ``torch.export`` archive (``.pt2``, exported with a dynamic
    number of cables for an actuator policy), or with ``trust_pickle`` a pickled module
    (``torch.save(module)``: unpickling runs code, so only for files you trust)."""
    torch = _torch()
    if not Path(path).is_file():
        raise ValueError(f"controller file {path!r} does not exist")
    if path.endswith(".pt2"):
        try:
            return torch.export.load(path).module()
        except Exception as error:  # noqa: BLE001 - any unreadable archive gets one clear line
            raise ValueError(f"{path} is not a readable torch.export archive ({error.__class__.__name__})") from error
    if not trust_pickle:
        raise ValueError(
            f"{path} is neither a marl policy checkpoint nor a torch.export archive (.pt2); "
            "a pickled module loads only with --trust-pickle (trust_pickle=True), which runs the code inside it"
        )
    module = torch.load(path, map_location="cpu", weights_only=False)
    if not callable(module):
        raise ValueError(f"{path!r} holds a {type(module).__name__}, not a module: save the module itself (torch.save(module, path))")
    return module
