"""Force Only: the choice against brute force, the cone's axis against the true arm, and
acting with the committed force model.

The true arm (``arm_polyline``, privileged) is read here only, to score the axis the
policy estimates from the point cloud.
"""

from __future__ import annotations

import inspect
import math
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

from fcvp_rl.baselines import get_method, list_methods, make_method
from fcvp_rl.baselines.force_only import (
    RECORDED_KEYS,
    ForceOnly,
    ForceOnlyPolicy,
    arm_ends,
    progression_axis,
)
from fcvp_rl.engine.evaluate import evaluate
from fcvp_rl.envs import DressingEnv, ScriptedController
from fcvp_rl.envs.bodies import BODIES_PER_REGION, REGIONS, sample_body
from fcvp_rl.envs.pointcloud import sample_capsule_surface
from fcvp_rl.envs.scene_batch import ARM_CAPSULES

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "results" / "fcvp_cpu" / "force_model" / "force_model.pt"
FAST = dict(settle_steps=3, substeps=10)
KEYS = ["pointcloud", "point_class", "point_mask", "force_history"]
# two bodies per pose region, gown and cardigan
EPISODES = [
    (r, b, g) for r in range(4) for b, g in ((4 + 9 * r, "gown"), (40 - 7 * r, "cardigan_1"))
]


pytestmark = pytest.mark.usefixtures("one_thread")


class Distance:
    """A stand-in force model: the predicted force is ``|a - a*|``, std ``0.1 |a - a*|``,
    with ``a*`` one target action per env (its latent)."""

    in_keys = KEYS

    def __init__(self, targets: torch.Tensor, past_actions: int = 0) -> None:
        self.targets = targets
        self.config = SimpleNamespace(past_actions=past_actions)
        self.encoded: list[int] = []

    def encode(self, pointcloud, point_class, point_mask, geometry=None):
        self.encoded.append(pointcloud.shape[0])
        return self.targets

    def predict(self, latent, force_history, actions, past_actions=None):
        force = (actions - latent.unsqueeze(1)).norm(dim=-1)
        return force, 0.1 * force


def angle_deg(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    cos = (u * v).sum(-1) / (u.norm(dim=-1) * v.norm(dim=-1))
    return torch.rad2deg(torch.acos(cos.clamp(-1, 1)))


def true_direction(polyline: torch.Tensor, gripper: torch.Tensor) -> torch.Tensor:
    """The hand-to-shoulder direction ``(B, 3)`` of the arm segment nearest the gripper."""
    a, b = polyline[:, :-1], polyline[:, 1:]  # fingertip-wrist, wrist-elbow, elbow-shoulder
    ab = b - a
    t = (((gripper.unsqueeze(1) - a) * ab).sum(-1) / (ab * ab).sum(-1)).clamp(0, 1)
    seg = (a + t.unsqueeze(-1) * ab - gripper.unsqueeze(1)).norm(dim=-1).argmin(-1)
    return ab[torch.arange(len(seg)), seg]


@pytest.fixture(scope="module")
def env() -> DressingEnv:
    return DressingEnv(num_envs=len(EPISODES), physics="sim_b", episodes=EPISODES, **FAST)


@pytest.fixture(scope="module")
def reset_obs(env) -> TensorDict:
    return env.reset()


# ------------------------------------------------------------------------- the choice


def test_the_choice_is_the_lowest_predicted_force_of_candidates_in_the_cone(reset_obs):
    obs = reset_obs.clone()
    B = obs.batch_size[0]
    targets = torch.linspace(-1, 1, B * 6).reshape(B, 6)
    options = dict(num_candidates=96, cone_angle_deg=25.0, min_step=0.5, rotation_scale=0.2,
                   seed=3)  # fmt: skip
    model = Distance(targets)
    rng = torch.get_rng_state()
    decision = ForceOnlyPolicy(model, **options).choose(obs)
    assert torch.equal(torch.get_rng_state(), rng)  # its own generator
    assert model.encoded == [B]  # one encoding per env, for all its candidates
    cand, axis = decision["candidates"], decision["axis"]
    assert cand.shape == (B, 96, 6) and axis.shape == (B, 3)
    for b in range(B):  # brute force
        forces = [float((c - targets[b]).norm()) for c in cand[b]]
        best = min(range(len(forces)), key=forces.__getitem__)
        assert torch.equal(decision["action"][b], cand[b, best])
        assert decision["predicted_force"][b] == pytest.approx(forces[best])
        assert decision["predicted_force_std"][b] == pytest.approx(0.1 * forces[best])
    # in the cone, the box and the ranges; candidate 0 the axis itself
    assert torch.allclose(axis.norm(dim=-1), torch.ones(B))
    assert (angle_deg(cand[..., :3], axis.unsqueeze(1)) <= 25.0 + 1e-3).all()
    assert cand.abs().max() <= 1
    length = cand[..., :3].norm(dim=-1)
    assert (length[:, 1:] >= 0.5 - 1e-6).all() and (length <= 1 + 1e-6).all()
    assert (cand[:, 1:, 3:].abs() <= 0.2).all() and cand[:, 1:, 3:].abs().max() > 0.1
    assert torch.allclose(cand[:, 0], torch.cat([axis, torch.zeros(B, 3)], -1))
    # the same seed draws the same candidates (at reset the shoulder is far: none is
    # shortened by stop_short); forward writes the decision
    again = ForceOnlyPolicy(Distance(targets), **options)
    assert torch.equal(again.sample(axis), cand)
    again.set_seed(3)
    out = again(obs)
    assert torch.equal(out["action"], decision["action"])
    assert torch.equal(out["force_only_axis"], axis)
    assert out["force_only_predicted_force"].shape == (B, 1)
    assert set(RECORDED_KEYS) | {"action"} <= set(out.keys())


def test_candidates_are_uniform_on_the_cap_full_steps_without_rotation_by_default():
    axis = torch.nn.functional.normalize(torch.tensor([[0.3, -1.0, 0.2], [0.0, 0.0, 1.0]]), dim=-1)
    policy = ForceOnlyPolicy(Distance(torch.zeros(2, 6)), num_candidates=4000,
                             cone_angle_deg=60.0, include_axis=False)  # fmt: skip
    cand = policy.sample(axis)
    assert torch.allclose(cand[..., :3].norm(dim=-1), torch.ones(2, 4000))  # min_step 1
    assert torch.equal(cand[..., 3:], torch.zeros(2, 4000, 3))  # rotation_scale 0
    cos = (cand[..., :3] * axis.unsqueeze(1)).sum(-1)
    assert cos.min() >= 0.5 - 1e-6
    # uniform on the cap: cos(theta) uniform on [cos 60, 1], azimuths balanced around the axis
    assert (cos > 0.75).float().mean(-1).sub(0.5).abs().max() < 0.03
    mean = torch.nn.functional.normalize(cand[..., :3].mean(1), dim=-1)
    assert (angle_deg(mean, axis) < 2.0).all()
    narrow = ForceOnlyPolicy(Distance(torch.zeros(2, 6)), cone_angle_deg=0.0).sample(axis)
    assert torch.allclose(narrow[..., :3], axis.unsqueeze(1).expand(-1, 64, -1), atol=1e-6)


def synthetic_arm(gripper_x: list[float]) -> TensorDict:
    """One env per gripper position: an arm along x, the thick upper arm from 0 to 0.3 m
    (its shoulder end, the outside of its cap, at x = -0.05), the thin rest to 0.6 m; the
    gripper 10 cm above the arm at ``x``."""
    B = len(gripper_x)
    a = torch.tensor([[0.0, 0, 0], [0.3, 0, 0]]).expand(B, 2, 3)
    b = torch.tensor([[0.3, 0, 0], [0.6, 0, 0]]).expand(B, 2, 3)
    radius = torch.tensor([0.05, 0.025]).expand(B, 2)
    g = torch.Generator().manual_seed(0)
    arm = sample_capsule_surface(a, b, radius, torch.ones(B, 2, dtype=torch.bool), 128,
                                 generator=g)  # fmt: skip
    grip = torch.tensor([[x, 0.0, 0.1] for x in gripper_x])
    return TensorDict(
        pointcloud=torch.cat([arm, grip.unsqueeze(1)], 1),
        point_class=torch.eye(3)[torch.tensor([1] * 128 + [2])].expand(B, -1, -1),
        point_mask=torch.ones(B, 129, dtype=torch.bool), gripper_pos=grip,
        force_history=torch.zeros(B, 5, 3), batch_size=[B],
    )  # fmt: skip


def test_the_progression_stops_short_of_the_shoulder_end():
    obs = synthetic_arm([0.5, 0.2, 0.02, -0.02, -0.1])
    B, targets = obs.batch_size[0], torch.zeros(obs.batch_size[0], 6)
    decision = ForceOnlyPolicy(Distance(targets), stop_short=0.05).choose(obs)
    axis, remaining = decision["axis"], decision["remaining"]
    assert (axis[:, 0] < -0.95).all()  # toward the thick end, along the arm
    assert torch.allclose(remaining, obs["gripper_pos"][:, 0] + 0.05, atol=0.015)
    # every full step shortened to what is left before stop_short, zero once there
    expected = ((remaining - 0.05) / 0.025).clamp(0, 1)
    length = decision["candidates"][..., :3].norm(dim=-1)
    assert torch.allclose(length, expected.unsqueeze(-1).expand(B, 64), atol=1e-5)
    assert expected[0] == 1 and 0 < expected[2] < 1 and expected[3] == expected[4] == 0
    assert torch.equal(decision["action"][3:], torch.zeros(2, 6))
    bare = ForceOnlyPolicy(Distance(targets), stop_short=None).choose(obs)
    assert torch.allclose(bare["candidates"][..., :3].norm(dim=-1), torch.ones(B, 64))


# ------------------------------------------------------------------------- the axis


def test_the_shoulder_end_is_the_thicker_end_for_every_body():
    """Every body of every region, three arm clouds each, sampled as the env samples them."""
    bodies = [sample_body(r, i) for r in range(len(REGIONS)) for i in range(BODIES_PER_REGION)]
    caps = list(ARM_CAPSULES)
    a, b, r = (torch.stack([getattr(x, k)[caps] for x in bodies])
               for k in ("capsule_a", "capsule_b", "capsule_radius"))  # fmt: skip
    poly = torch.stack([x.arm_polyline for x in bodies])
    for seed in range(3):
        g = torch.Generator().manual_seed(seed)
        cloud = sample_capsule_surface(a, b, r, torch.ones(r.shape, dtype=torch.bool), 128,
                                       generator=g)  # fmt: skip
        cls = torch.zeros_like(cloud)
        cls[..., 1] = 1.0
        hand, shoulder = arm_ends(cloud, cls, torch.ones(cloud.shape[:2], dtype=torch.bool))
        assert ((hand - poly[:, 0]).norm(dim=-1) < 0.1).all()  # at the fingertip
        assert ((shoulder - poly[:, 3]).norm(dim=-1) < 0.08).all()  # at the shoulder joint


def test_the_axis_runs_along_the_arm_toward_the_shoulder_in_every_region(env, reset_obs):
    """At reset and over the first steps of scripted dressing (the gripper moving as it
    should), against the true hand-to-shoulder direction of the limb under the gripper."""
    td, controller = reset_obs.clone(), ScriptedController.for_env(env)
    region = td["region"].flatten()
    errors = []
    for _ in range(6):
        axis = progression_axis(td["pointcloud"], td["point_class"], td["point_mask"],
                                td["gripper_pos"])  # fmt: skip
        errors.append(angle_deg(axis, true_direction(td["arm_polyline"], td["gripper_pos"])))
        td = step_mdp(env.step(controller(td)))
    worst = torch.stack(errors).amax(0)
    per_region = {REGIONS[k]: round(float(worst[region == k].max()), 1) for k in range(4)}
    # measured here: at most 3.1, 7.7, 4.5 and 4.0 degrees (forward, bent, abducted,
    # lowered); over 15 bodies per region, 3.2, 7.0, 4.2 and 3.5
    assert (worst < 20.0).all(), f"worst angle per region, degrees: {per_region}"


def test_the_clouds_need_arm_points():
    cloud, cls = torch.rand(2, 5, 3), torch.zeros(2, 5, 3)
    cls[0, :, 1] = 1.0  # env 1 has no arm point
    with pytest.raises(ValueError, match=r"cloud\(s\) \[1\] have no arm points"):
        progression_axis(cloud, cls, torch.ones(2, 5, dtype=torch.bool), torch.zeros(2, 3))


# ------------------------------------------------------------------------- the method


def method_from_yaml(**overrides) -> ForceOnly:
    cfg = OmegaConf.merge(
        {"seed": 7}, {"method": OmegaConf.load(ROOT / "configs" / "method" / "force_only.yaml")}
    )
    return make_method(OmegaConf.to_container(cfg.method, resolve=True), **overrides)


def test_the_yaml_names_every_option_and_gives_the_policys_defaults():
    cfg = OmegaConf.to_container(
        OmegaConf.load(ROOT / "configs" / "method" / "force_only.yaml"), resolve=False
    )
    assert cfg.pop("name") == "force_only" and cfg.pop("seed") == "${seed}"
    fields = ForceOnly.__dataclass_fields__
    assert set(cfg) == set(fields) - {"seed", "force_model_loader"}
    defaults = inspect.signature(ForceOnlyPolicy.__init__).parameters
    assert all(cfg[k] == defaults[k].default for k in cfg if k != "force_model_path")
    method = method_from_yaml()
    assert isinstance(method, ForceOnly) and method.seed == 7
    assert "force_only" in list_methods()
    training = get_method("force_only").training
    assert training.sims == ("sim_b",) and training.sim_b_trajectories == 225


def test_clear_errors_for_missing_checkpoints_past_actions_and_bad_options():
    env_like = SimpleNamespace(device=torch.device("cpu"), max_translation=0.025)
    with pytest.raises(ValueError, match="set force_model_path"):
        make_method("force_only").make_policy(env_like)

    def loader(path, device):
        return Distance(torch.zeros(1, 6), past_actions=3)

    reads_past = make_method("force_only", force_model_path="m.pt", force_model_loader=loader)
    with pytest.raises(ValueError, match=r"no past actions \(it keeps none\); this one reads 3"):
        reads_past.make_policy(env_like)
    for bad in (dict(num_candidates=0), dict(cone_angle_deg=120.0), dict(min_step=0.0),
                dict(rotation_scale=1.5), dict(local_radius=0.0)):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            ForceOnlyPolicy(Distance(torch.zeros(1, 6)), **bad)


@pytest.mark.skipif(not CHECKPOINT.is_file(), reason="the committed force model is missing")
def test_it_acts_with_the_committed_force_model(env):
    method = method_from_yaml(force_model_path=str(CHECKPOINT))
    view = DressingEnv(num_envs=2, physics="sim_b", garments=("gown",), **FAST).policy_view()
    check_env_specs(view)
    with torch.no_grad():  # on the policy view: finite actions in the box
        rollout = view.rollout(3, policy=method.make_policy(view))
    assert rollout["action"].shape == (2, 3, 6) and torch.isfinite(rollout["action"]).all()
    assert rollout["action"].abs().max() <= 1
    assert torch.isfinite(rollout["force_only_predicted_force"]).all()
    # along its own path (every region), the axis stays on the arm
    with torch.no_grad():
        own = env.rollout(4, policy=method.make_policy(env))
    assert own["action"].abs().max() <= 1 and torch.isfinite(own["action"]).all()
    truth = true_direction(own["arm_polyline"].flatten(0, 1), own["gripper_pos"].flatten(0, 1))
    assert (angle_deg(own["force_only_axis"].flatten(0, 1), truth) < 20.0).all()
    records, forces = evaluate(method, "sim_b", [(0, 36, "gown"), (3, 40, "cardigan_1")],
                               num_envs=2, env_options=dict(FAST, horizon=5),
                               progress=False)  # fmt: skip
    assert [r["region"] for r in records] == [0, 3]
    for record, series in zip(records, forces, strict=True):
        assert 1 <= record["steps"] <= 5 and len(series["force"]) == record["steps"]
        assert math.isfinite(record["dressed_ratio"]) and math.isfinite(record["peak_force"])
