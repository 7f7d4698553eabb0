"""Vision with Random Actions (the paper's Sec. V-B): ``pi_v`` with uniform actions mixed in.

Each action of the vision policy is replaced, with probability ``p`` (0.1), by one drawn
uniformly from ``[-1, 1]^6``: the distribution the force model's data is collected with
(Sec. IV-C). (Sec. V-B's sentence swaps ``p`` and ``1 - p``; with ``p = 0.1`` that would
act at random 90% of the time, so Sec. IV-C's reading is used.) The policy's part is its
mode under ``ExplorationType.DETERMINISTIC`` (evaluation) and a sample under ``RANDOM``
(data collection).
"""

from __future__ import annotations

from dataclasses import dataclass

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from fcvp_rl.baselines.registry import Method, Training, register_method
from fcvp_rl.baselines.vision_only import load_actor
from fcvp_rl.core.options import method_options
from fcvp_rl.core.rng import LazyGenerator, mix_uniform

DEFAULTS = method_options("vision_random")
""":class:`UniformMix`'s default options: ``configs/method/vision_random.yaml``'s values
(``${seed}`` at 0), read once at import, so each is written only there."""


class UniformMix(TensorDictModuleBase):
    """Runs ``actor``, then replaces each ``action`` by a uniform one with probability ``p``.

    Args:
        actor: writes ``action`` in ``[-1, 1]^d``.
        uniform_prob: ``p``.
        seed: seed of its own ``torch.Generator`` (the global RNG is left alone).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> zero = lambda td: td.set("action", torch.zeros(*td.batch_size, 6))
        >>> zero.in_keys, zero.out_keys = [], ["action"]
        >>> out = UniformMix(zero, uniform_prob=0.5)(TensorDict(batch_size=[1000]))
        >>> replaced = out["action"].ne(0).any(-1).float().mean().item()
        >>> 0.45 < replaced < 0.55
        True
    """

    def __init__(
        self,
        actor,
        uniform_prob: float = DEFAULTS["uniform_prob"],
        seed: int = DEFAULTS["seed"],
    ) -> None:
        if not 0.0 <= uniform_prob <= 1.0:
            raise ValueError(f"uniform_prob must lie in [0, 1], got {uniform_prob}")
        super().__init__()
        self.actor = actor
        self.in_keys, self.out_keys = list(actor.in_keys), list(actor.out_keys)
        self.uniform_prob = float(uniform_prob)
        self.seed = int(seed)
        self._generator = LazyGenerator(seed)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict = self.actor(tensordict)
        action = tensordict.get("action")
        mixed, _ = mix_uniform(action, self.uniform_prob, self._generator.on(action.device))
        return tensordict.set("action", mixed)


@register_method("vision_random")
@dataclass
class VisionRandom(Method):
    """The vision policy with each action replaced by a uniform one with probability ``p``.

    Args:
        policy_path: the vision policy checkpoint (``vision_only``'s).
        uniform_prob: ``p``.
        seed: seed of the uniform actions.
    """

    training = Training(
        sims=("sim_a",),
        data="none of its own: the vision_only policy",
        sim_b_trajectories=0,
        uses=("vision_only",),
    )

    # the values live in configs/method/vision_random.yaml only (make_method fills them from it)
    policy_path: str | None
    uniform_prob: float
    seed: int

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        return UniformMix(load_actor(self.policy_path, env), self.uniform_prob, self.seed)


__all__ = ["UniformMix", "VisionRandom"]
