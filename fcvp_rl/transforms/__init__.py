"""TorchRL transforms of the method, installed as ``fcvp_rl.transforms``.

:class:`FCVPTransform` is FCVP's action filter (the paper's random shooting, Sec. IV-B)
for any TorchRL env whose TensorDict has the keys of docs/keys.md;
:class:`ExecutedAction` is the collector ``postproc`` that puts the action it executed
where a learner reads ``action``. :class:`VisionFeatures`, :class:`ResidualAction` and
:class:`AnchorAction` put the frozen vision policy inside the env for the baselines
fine-tuned in sim B (:mod:`fcvp_rl.transforms.vision`).
"""

from fcvp_rl.transforms.fcvp import RECORDED_KEYS, ExecutedAction, FCVPTransform, ForceModel
from fcvp_rl.transforms.vision import AnchorAction, ResidualAction, VisionFeatures

__all__ = [
    "RECORDED_KEYS",
    "AnchorAction",
    "ExecutedAction",
    "FCVPTransform",
    "ForceModel",
    "ResidualAction",
    "VisionFeatures",
]
