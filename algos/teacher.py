"""Learning from a teacher's actions: the imitation loss and a label transform.

The scripted controller (:class:`~fcvp_rl.envs.ScriptedController`) reads privileged
state; a student reads the policy view. :func:`teacher_nll` is the maximum-likelihood
loss of both DAgger and SAC's behaviour-cloning term (:func:`teacher_mse` the term's
alternative that leaves the actor's scale to the entropy); :class:`TeacherLabel` writes the
teacher's action beside every observation an env emits, so any collector's data
carries labels.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform
from torchrl.modules import ProbabilisticActor

TEACHER_KEY = "teacher_action"
TARGET_EDGE = 0.02
"""The teacher's targets are pulled this far inside the action box (see :func:`teacher_nll`)."""


def _target(batch: TensorDictBase) -> torch.Tensor:
    """The teacher's action, pulled ``TARGET_EDGE`` inside the action box."""
    return batch[TEACHER_KEY].clamp(-1 + TARGET_EDGE, 1 - TARGET_EDGE)


def teacher_nll(actor: ProbabilisticActor, batch: TensorDictBase) -> torch.Tensor:
    """Mean ``-log pi(teacher_action | o)`` under the actor's ``TanhNormal``.

    The scripted teacher saturates its rotation at the action box, so its targets are
    pulled ``TARGET_EDGE`` inside it (2% of the step): near +-1 a TanhNormal's density needs an
    unbounded mean, which would swamp the fit of the other dimensions.
    """
    dist = actor.get_dist(batch.copy())  # a shallow copy: loc and scale stay out of the batch
    return -dist.log_prob(_target(batch)).mean()


def teacher_mse(actor: ProbabilisticActor, batch: TensorDictBase) -> torch.Tensor:
    """Mean squared distance between the actor's deterministic action and the teacher's.

    TD3+BC's anchor: unlike :func:`teacher_nll` it reads only the distribution's mean, so
    the scale gets no gradient from it and SAC's temperature sets it. Under the likelihood
    a near-deterministic teacher drives the scale to its floor, where moving the mean by
    one scale costs a nat: a hard constraint. Targets are pulled ``TARGET_EDGE`` inside
    the box as in :func:`teacher_nll`.
    """
    dist = actor.get_dist(batch.copy())
    return (dist.deterministic_sample - _target(batch)).pow(2).sum(-1).mean()


BC_LOSSES = {"nll": teacher_nll, "mse": teacher_mse}
"""SAC's behaviour-cloning terms by ``SACConfig.bc_loss``."""


class TeacherLabel(Transform):
    """Writes ``teacher(observation)["action"]`` as ``teacher_action`` at reset and step.

    Args:
        teacher: reads a TensorDict of observations (privileged keys included) and
            writes an ``action``; it is given a copy.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from fcvp_rl.envs import DressingEnv, ScriptedController
        >>> env = DressingEnv(num_envs=1, garments=("gown",), settle_steps=2, substeps=10)
        >>> env = TransformedEnv(env, TeacherLabel(ScriptedController.for_env(env)))
        >>> env.reset()["teacher_action"].shape
        torch.Size([1, 6])
    """

    def __init__(self, teacher: Callable[[TensorDictBase], TensorDictBase]) -> None:
        super().__init__(in_keys=[], out_keys=[TEACHER_KEY])
        self.teacher = teacher

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        label = self.teacher(next_tensordict.copy())["action"]
        return next_tensordict.set(TEACHER_KEY, label.detach())

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase):
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = (*observation_spec.shape, 6)
        observation_spec[TEACHER_KEY] = Bounded(-1, 1, shape=shape, device=observation_spec.device)
        return observation_spec
