"""The dressing env: specs, resets, seeding, bad actions, settling, the scripted
controller, sim A against sim B, the registry and the gymnasium id."""

from __future__ import annotations

import gymnasium
import pytest
import sapien
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from fcvp_rl.envs import (
    DressingEnv,
    ScriptedController,
    list_envs,
    load_env_config,
    make_env,
    make_env_from_config,
)
from fcvp_rl.envs.cloth import box_sdf, capsule_sdf

FAST = {"settle_steps": 3, "substeps": 10}


@pytest.fixture(scope="module")
def env4():
    return DressingEnv(num_envs=4, garments=("gown", "cardigan_1"), seed=0, **FAST)


@pytest.mark.parametrize("num_envs", [1, 4])
def test_check_env_specs(num_envs, env4):
    env = env4 if num_envs == 4 else DressingEnv(num_envs=1, seed=0, **FAST)
    check_env_specs(env)


def test_observation_keys_follow_the_design(env4):
    td = env4.reset()
    Np = env4.num_points
    assert td["pointcloud"].shape == (4, Np, 3)
    assert td["point_class"].shape == (4, Np, 3) and td["point_mask"].shape == (4, Np)
    real = td["point_mask"]
    assert torch.equal(td["point_class"][real].sum(-1), torch.ones(int(real.sum())))
    assert (td["point_class"][:, -1, 2] == 1).all()  # the gripper point, last
    assert torch.allclose(td["pointcloud"][:, -1], td["gripper_pos"])
    for key, shape in {"ee_force": 3, "arm_force": 1, "force": 1, "cost": 1}.items():
        assert td[key].shape == (4, shape)
    assert torch.allclose(td["ee_force"], torch.zeros(4, 3))  # tared at reset


def test_partial_reset_only_touches_the_masked_envs(env4):
    env4.reset()
    td = env4.rand_step(env4.reset())
    before = env4.garment_state.clone()
    mask = torch.tensor([[True], [False], [False], [True]])
    env4.reset(TensorDict({"_reset": mask}, batch_size=[4]))
    after = env4.garment_state
    for i in (1, 2):
        assert torch.equal(after["pos"][i], before["pos"][i])
    assert int(env4.task.steps[1]) == 1 and int(env4.task.steps[0]) == 0
    assert td["next", "reward"].shape == (4, 1)


def test_rollout_with_partial_resets_runs_past_episode_ends():
    env = DressingEnv(num_envs=2, garments=("gown",), horizon=3, seed=1, **FAST)
    td = env.rollout(7, break_when_any_done=False)
    assert td.batch_size == (2, 7)
    assert td["next", "truncated"][:, 2].all()  # horizon reached at step 3
    assert torch.isfinite(td["next", "pointcloud"]).all()


def _episode(seed: int, steps: int = 4):
    env = DressingEnv(num_envs=2, garments=("gown", "cardigan_2"), seed=seed, **FAST)
    torch.manual_seed(123)
    return env.rollout(steps), list(env.episodes)


def test_same_seed_same_episode():
    (a, ids_a), (b, ids_b) = _episode(3), _episode(3)
    assert ids_a == ids_b
    for key in ("pointcloud", "ee_force", "arm_force", "reward", "dressed_ratio"):
        assert torch.equal(a["next", key], b["next", key]), key
    _, ids_c = _episode(4)
    assert ids_c != ids_a


def test_bad_actions_raise_clear_errors_and_out_of_range_is_clipped(env4):
    env4.reset()
    nan = torch.zeros(4, 6)
    nan[2, 1] = float("nan")
    with pytest.raises(ValueError, match=r"NaN/inf in env\(s\) \[2\]"):
        env4.step(TensorDict({"action": nan}, batch_size=[4]))
    with pytest.raises(ValueError, match="shape"):
        env4.step(TensorDict({"action": torch.zeros(4, 5)}, batch_size=[4]))
    start = env4.garment_state.clone()
    big = env4.step(TensorDict({"action": torch.full((4, 6), 7.0)}, batch_size=[4]))["next"]
    clipped_state = env4.garment_state.clone()
    env4._state = start
    unit = env4.step(TensorDict({"action": torch.ones(4, 6)}, batch_size=[4]))["next"]
    assert torch.equal(clipped_state["target_pos"], env4.garment_state["target_pos"])
    assert torch.equal(big["ee_force"], unit["ee_force"])


def _min_clearance(env: DressingEnv) -> torch.Tensor:
    """Smallest signed distance of any real particle to the body, per env."""
    cols = env.world.colliders()
    pos = env.garment_state["pos"]
    best = torch.full((env.num_envs,), float("inf"))
    for c in range(cols.num_capsules):
        d, _ = capsule_sdf(
            pos,
            cols.capsule_a[:, c : c + 1],
            cols.capsule_b[:, c : c + 1],
            cols.capsule_radius[:, c : c + 1],
        )
        d = torch.where(env.slots.tables["particle_mask"], d, torch.inf)
        best = torch.minimum(best, d.amin(-1))
    return best


@pytest.mark.parametrize("region", [0, 1, 2, 3])
def test_settled_garment_is_outside_the_body(region):
    env = DressingEnv(
        num_envs=2, garments=("gown", "cardigan_1"), regions=(region,), seed=region, settle_steps=10
    )
    env.reset()
    assert (_min_clearance(env) > 0).all()
    # at rest, the gripper and the arm together carry the garment's weight; the tare
    # is the gripper's share (less where the sleeve lies on a bent forearm), pointing down
    state, cols = env._state, env.world.colliders()
    pin, body = torch.zeros(2, 3), torch.zeros(2, 3)
    for _ in range(5):
        state, forces = env.solver.step(state, state["target_pos"], state["target_quat"], cols)
        pin += forces["pin_force"] / 5
        body += forces["contact_force"].sum(1) / 5
    weight = env.solver.model.cloth_mass * 9.81
    torch.testing.assert_close(-(pin[:, 2] + body[:, 2]), weight, rtol=0.05, atol=0.0)
    assert (env._tare[:, 2] < -0.1 * weight).all()


SCRIPTED = [(r, 0, "gown") for r in range(4)] + [(0, 1, "cardigan_1"), (2, 1, "cardigan_1")]


def test_scripted_controller_dresses_the_arm_in_every_region():
    # the gown on all four arm poses, a cardigan on two: success within 35 steps, and
    # the sleeve really goes onto the arm, through no face and with no safety stop.
    # Measured unperturbed and with --cloth-jitter 1-3: success at steps 16-26, peak
    # arm_force <= 2.6 N (the stop is 15 N), in every episode: robust per episode as it is
    env = DressingEnv(num_envs=len(SCRIPTED), episodes=SCRIPTED, horizon=40)
    td = env.rollout(35, ScriptedController.for_env(env), break_when_any_done=False)
    success = td["next", "success"].squeeze(-1)
    assert success.any(1).all(), td["next", "dressed_ratio"][:, ::5, 0]
    assert not td["next", "done"].any()  # fixed horizon: success does not end an episode
    for i in range(len(SCRIPTED)):
        first = int(success[i].float().argmax())
        assert td["next", "arm_through_cloth"][i, : first + 1].max().item() == 0
        assert not td["next", "safety_stop"][i, : first + 1].any()
    # success is kept once reached; the max ratio never falls
    assert (success.float().diff(dim=1) >= 0).all()
    assert (td["next", "max_dressed_ratio"].diff(dim=1) >= 0).all()


# bodies, garments and regions on which the scripted controller rarely hits the safety
# stop in either sim (16 tried; these 9 stopped once in the 11 x 9 episodes below)
SIM_AB = [(0, 0, "cardigan_1"), (1, 9, "gown"), (2, 20, "cardigan_2"), (0, 40, "cardigan_4"),
          (2, 14, "gown"), (0, 12, "gown"), (2, 3, "cardigan_3"), (3, 8, "gown"),
          (2, 38, "cardigan_1")]  # fmt: skip


def test_sim_a_and_sim_b_read_different_forces_on_the_same_trajectory():
    # sim-A scripted action sequences, replayed open-loop in sim B, no reset between. Sim B
    # is stiffer, heavier and has more friction, so it reads more force, but by how much
    # differs from episode to episode and from CPU to CPU (one episode read 3.3x on one
    # machine, 1.47x on another): the median over episodes is what is asserted. Per-episode
    # B/A ratio of the mean force over these 9 episodes, measured unperturbed and with
    # --cloth-jitter 1-6 (-march=native build), then unperturbed and 1-3 (x86-64-v2), 11 x
    # 9: arm_force min 0.91, medians 1.62-2.00; |ee_force| min 1.04, medians 1.76-2.43
    kw = {"num_envs": len(SIM_AB), "episodes": SIM_AB, "seed": 0, "horizon": 40}
    env_a = DressingEnv(physics="sim_a", **kw)
    td_a = env_a.rollout(30, ScriptedController.for_env(env_a), break_when_any_done=False)
    env_b = DressingEnv(physics="sim_b", **kw)
    env_b.reset()
    steps = [env_b.step(TensorDict({"action": a}, batch_size=[len(SIM_AB)]))["next"].clone()
             for a in td_a["action"].unbind(1)]  # fmt: skip
    td_b = torch.stack(steps, 1)
    for key in ("arm_force", "ee_force"):
        mean_a = td_a["next", key].norm(dim=-1).mean(1)
        mean_b = td_b[key].norm(dim=-1).mean(1)
        assert (mean_b / mean_a).median() > 1.3, (key, mean_b / mean_a)


def test_registry_and_gymnasium_id():
    assert "Dressing-v0" in list_envs()
    with pytest.raises(ValueError, match="unknown env"):
        make_env("Dresing-v0")
    with pytest.raises(ValueError, match="unknown physics set"):
        make_env("Dressing-v0", physics="sim_z")
    env = make_env("Dressing-v0", num_envs=2, physics="sim_b", seed=0, **FAST)
    assert env.batch_size == (2,) and env.physics.name == "sim_b"
    genv = gymnasium.make("fcvp_rl/Dressing-v0", garments=("gown",), **FAST)
    obs, _ = genv.reset(seed=0)
    assert obs["pointcloud"].shape == (genv.unwrapped.env.num_points, 3)
    obs, reward, terminated, truncated, _ = genv.step(genv.action_space.sample())
    assert isinstance(reward, float) and not terminated


@pytest.mark.parametrize("name", ["sim_a", "sim_b"])
def test_packaged_env_configs_build(name):
    env = make_env_from_config(load_env_config(name), num_envs=1, **FAST)
    assert env.physics.name == name
    env.reset()
    assert env.episodes[0].garment in load_env_config(name)["garments"]
    with pytest.raises(ValueError, match="unknown physics key"):
        make_env_from_config({"id": "Dressing-v0", "physics": {"stifness_scale": 2.0}})


def test_a_repeated_reset_reuses_the_settled_garment():
    env = DressingEnv(num_envs=1, garments=("gown",), episodes=[(2, 5, "gown")], **FAST)
    first = env.reset()
    calls = []
    step = env.solver.step
    env.solver.step = lambda *a: calls.append(1) or step(*a)
    env.rand_step(first)
    calls.clear()
    again = env.reset()
    assert calls == []  # no settling: the cached state came back
    assert torch.equal(again["armhole_center"], first["armhole_center"])


def test_shapes_added_to_a_sapien_scene_collide_with_the_cloth():
    env = DressingEnv(num_envs=2, episodes=[(0, 0, "gown")], **FAST)
    env.reset()
    pos = env.garment_state["pos"][0]
    low = pos[pos[:, 2].argmin()]
    # a table whose top is 5 cm above the lowest cloth: it must lift the hem and carry weight
    builder = env.scenes[0].create_actor_builder()
    builder.add_box_collision(half_size=[0.5, 0.5, 0.05])
    table = builder.build_kinematic(name="table")
    table.set_pose(sapien.Pose([float(low[0]), float(low[1]), float(low[2])]))
    env.refresh_colliders()
    for _ in range(4):
        out = env.step(TensorDict({"action": torch.zeros(2, 6)}, batch_size=[2]))["next"]
    cols = env.world.colliders()
    assert cols.num_boxes == 1 and cols.box_active.tolist() == [[True], [False]]
    inside, _ = box_sdf(
        env.garment_state["pos"][0], cols.box_center[0, 0], cols.box_rot[0, 0], cols.box_half[0, 0]
    )
    assert inside.min() > -1e-3  # nothing in the table
    # env 1 is the same garment on the same body without a table: the table carries weight
    assert out["ee_force"][0, 2] - out["ee_force"][1, 2] > 0.05


def test_settle_all_and_a_saved_cache_make_resets_free(tmp_path):
    kw = {"num_envs": 2, "episodes": [(0, 0, "gown"), (0, 1, "gown"), (3, 2, "gown")], **FAST}
    env = DressingEnv(**kw)
    assert env.settle_all() == 3
    assert env.settle_all() == 0  # all cached
    path = tmp_path / "settled.pt"
    assert env.save_settled(path) == 3

    fresh = DressingEnv(**kw)
    assert fresh.load_settled(path) == 3
    calls = []
    step = fresh.solver.step
    fresh.solver.step = lambda *a: calls.append(1) or step(*a)
    for _ in range(3):
        fresh.reset()
    assert calls == []
    assert fresh.cache.keys() == env.cache.keys()
    for key in env.cache:
        state, tare, _ = env.cache[key]
        assert torch.equal(fresh.cache[key][0]["pos"], state["pos"])
        assert torch.equal(fresh.cache[key][1], tare)


def test_a_bad_settle_cache_is_a_clear_error_and_loses_nothing(tmp_path):
    kw = {"num_envs": 1, "episodes": [(0, 0, "gown")], **FAST}
    env = DressingEnv(**kw)
    env.settle_all()
    good = tmp_path / "settled.pt"
    env.save_settled(good)
    broken = tmp_path / "broken.pt"
    broken.write_bytes(good.read_bytes()[:100])
    other = DressingEnv(**{**kw, "settle_steps": 4})
    with pytest.raises(ValueError, match="cannot read"):
        other.load_settled(broken)
    with pytest.raises(ValueError, match="settle_steps"):
        other.load_settled(good)
    assert len(other.cache) == 0


def test_cloth_backends_build_the_same_env_and_keep_their_caches_apart(tmp_path):
    kw = {"num_envs": 1, "episodes": [(1, 0, "gown")], "seed": 0, **FAST}
    fast, reference = DressingEnv(**kw), DressingEnv(**kw, cloth_backend="torch")
    assert (fast.solver.backend, reference.solver.backend) == ("cpp", "torch")
    check_env_specs(reference)
    fast.settle_all()
    fast.save_settled(tmp_path / "settled.pt")
    with pytest.raises(ValueError, match="cloth_backend"):  # equal physics, other rounding
        reference.load_settled(tmp_path / "settled.pt")
    with pytest.raises(ValueError, match="cloth_backend"):
        DressingEnv(**kw, cloth_backend="fast")


def test_the_partial_arm_view_masks_what_the_camera_does_not_see():
    """``arm_view="partial"``: the arm points the camera does not see are masked out of the
    cloud (its keys and shapes as with the full view, the default) and
    ``arm_visible_share`` says how many are shown."""
    full = DressingEnv(num_envs=2, garments=("gown",), **FAST)
    partial = DressingEnv(num_envs=2, garments=("gown",), arm_view="partial", **FAST)
    check_env_specs(partial)
    a, b = full.reset(), partial.reset()
    assert a["pointcloud"].shape == b["pointcloud"].shape
    arm = slice(full.sensor_config.garment_points, -1)
    assert a["point_mask"][:, arm].all() and (a["arm_visible_share"] == 1).all()
    shown = b["point_mask"][:, arm].float().mean(-1, keepdim=True)
    assert torch.equal(shown, b["arm_visible_share"]) and (shown < 0.8).all() and (shown > 0).all()
    with pytest.raises(ValueError, match="arm_view"):
        DressingEnv(num_envs=1, arm_view="half", **FAST)
