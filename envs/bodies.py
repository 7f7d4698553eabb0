"""Seeded procedural human bodies made of capsules, and reading colliders from SAPIEN scenes.

World frame: z up, metres; the person stands at the origin facing +y and the
RIGHT arm (person's right = world +x) is the one being dressed. A body is five
capsules, in :data:`CAPSULE_NAMES` order: a vertical torso, a horizontal
shoulder (torso centre line to the shoulder joint), the upper arm, the forearm
and the hand (straight wrist: the hand continues along the forearm).

Anthropometry (adult, standing), each drawn uniformly per body:

=========================  ===============  ==========================================
quantity                   range (m)        notes
=========================  ===============  ==========================================
shoulder height            1.25 - 1.50      height of the shoulder joint
shoulder half-width        0.17 - 0.23      torso centre line to the shoulder joint
upper arm length           0.26 - 0.34      shoulder joint to elbow
forearm length             0.23 - 0.29      elbow to wrist
hand length                0.16 - 0.20      wrist to fingertip
upper arm radius           0.040 - 0.055
forearm radius             0.030 - 0.042
hand radius                0.022 - 0.030
torso radius               0.12 - 0.16      capped at shoulder half-width - 0.05, so
                                            the upper arm clears the torso
=========================  ===============  ==========================================

The torso axis runs vertically at x = y = 0 from shoulder height - 0.55 (hips)
to shoulder height - 0.05; the shoulder capsule runs horizontally at shoulder
height from the torso axis to the shoulder joint, radius 1.1 x the upper arm's.

Arm pose (degrees), drawn uniformly per body within its region. Flexion raises
the arm forward (about world x, toward +y), abduction raises it sideways
(toward +x), applied abduction first, so the upper arm points along
``(sin(abd), cos(abd) sin(flex), -cos(abd) cos(flex))``. The elbow bends the
forearm by the elbow angle toward ``(0, cos(flex), sin(flex))``, i.e. forward
for a hanging arm and upward for a raised one.

==  ========  =======  =========  =======  ========================================
id  region    flexion  abduction  elbow    the arm
==  ========  =======  =========  =======  ========================================
0   forward   75 - 95  0 - 15     0 - 15   straight, forward, roughly horizontal
1   bent      60 - 80  0 - 15     65 - 90  forward, forearm bent up
2   abducted  0 - 20   70 - 90    0 - 20   straight out sideways
3   lowered   30 - 45  15 - 30    10 - 30  down-forward, forearm pointing down
==  ========  =======  =========  =======  ========================================

The mean forearm directions of any two regions differ by more than 30 degrees,
and in every region the fingertip stays more than 0.3 m outside the torso and
the forearm and hand never touch it, so a sleeve can be pulled from the
fingertip to the shoulder.

Examples:
    >>> body = sample_body(region=1, index=7, seed=0)
    >>> body.arm_polyline.shape
    torch.Size([4, 3])
    >>> scene = make_scene()
    >>> entities = build_body(scene, body)
    >>> SceneColliders([scene]).read().capsule_a.shape
    torch.Size([1, 5, 3])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sapien
import torch
from torch import Tensor

from fcvp_rl.core.layout import BODIES_PER_REGION, REGIONS

from .cloth.colliders import Colliders

CAPSULE_NAMES: tuple[str, ...] = ("torso", "shoulder", "upper_arm", "forearm", "hand")

# (low, high) of each uniform draw, metres; the torso radius is further capped below.
ANTHROPOMETRY: dict[str, tuple[float, float]] = {
    "shoulder_height": (1.25, 1.50),
    "shoulder_half_width": (0.17, 0.23),
    "upper_arm_length": (0.26, 0.34),
    "forearm_length": (0.23, 0.29),
    "hand_length": (0.16, 0.20),
    "upper_arm_radius": (0.040, 0.055),
    "forearm_radius": (0.030, 0.042),
    "hand_radius": (0.022, 0.030),
    "torso_radius": (0.12, 0.16),
}
# The torso radius is at most the shoulder half-width minus this, metres.
TORSO_SHOULDER_GAP = 0.05
HIP_BELOW_SHOULDER = 0.55
TORSO_TOP_BELOW_SHOULDER = 0.05
SHOULDER_RADIUS_SCALE = 1.1

# Per region, (low, high) degrees of "flexion", "abduction", "elbow".
POSE_RANGES: tuple[dict[str, tuple[float, float]], ...] = (
    {"flexion": (75.0, 95.0), "abduction": (0.0, 15.0), "elbow": (0.0, 15.0)},
    {"flexion": (60.0, 80.0), "abduction": (0.0, 15.0), "elbow": (65.0, 90.0)},
    {"flexion": (0.0, 20.0), "abduction": (70.0, 90.0), "elbow": (0.0, 20.0)},
    {"flexion": (30.0, 45.0), "abduction": (15.0, 30.0), "elbow": (10.0, 30.0)},
)


@dataclass(frozen=True, eq=False)
class Body:
    """One procedural body: five capsules and the dressed arm's key points.

    Compare bodies with ``torch.equal`` on their tensors (``==`` is identity).

    Args:
        region: arm-pose region, an index into :data:`REGIONS`.
        index: body index within the region, ``0 .. BODIES_PER_REGION - 1``.
        capsule_a: ``(5, 3)`` first end point of each capsule axis, in
            :data:`CAPSULE_NAMES` order (torso: hips; shoulder: torso axis; arm
            capsules: the end nearer the shoulder).
        capsule_b: ``(5, 3)`` second end point.
        capsule_radius: ``(5,)`` metres.
        fingertip: ``(3,)`` tip of the hand (hand axis end plus its radius).
        wrist: ``(3,)``.
        elbow: ``(3,)``.
        shoulder: ``(3,)`` shoulder joint, the upper arm's proximal end.
        joints: ``(3,)`` float64 flexion, abduction and elbow angle, radians: the pose
            :func:`pose_arm` turns back into the arm's capsules.
    """

    region: int
    index: int
    capsule_a: Tensor
    capsule_b: Tensor
    capsule_radius: Tensor
    fingertip: Tensor
    wrist: Tensor
    elbow: Tensor
    shoulder: Tensor
    joints: Tensor

    @property
    def arm_polyline(self) -> Tensor:
        """``(4, 3)``: fingertip, wrist, elbow, shoulder (the dressing path)."""
        return torch.stack([self.fingertip, self.wrist, self.elbow, self.shoulder])

    @property
    def forearm_length(self) -> float:
        return float((self.wrist - self.elbow).norm())

    @property
    def upper_arm_length(self) -> float:
        return float((self.elbow - self.shoulder).norm())

    @property
    def arm_segments(self) -> Tensor:
        """``(3,)`` float64 upper arm, forearm and hand lengths, m."""
        line = self.arm_polyline.double()
        return (line[:-1] - line[1:]).norm(dim=-1).flip(0)

    @property
    def arm_length(self) -> float:
        """Fingertip to shoulder along :attr:`arm_polyline`, metres."""
        return float(self.arm_polyline.diff(dim=0).norm(dim=-1).sum())


def _check_body_id(region: int, index: int) -> None:
    if region not in range(len(REGIONS)):
        raise ValueError(
            f"region must be in 0..{len(REGIONS) - 1} ({', '.join(REGIONS)}), got {region!r}"
        )
    if index not in range(BODIES_PER_REGION):
        raise ValueError(f"index must be in 0..{BODIES_PER_REGION - 1}, got {index!r}")


def sample_body(region: int, index: int, seed: int = 0) -> Body:
    """Draws one body deterministically from ``(region, index, seed)``.

    Each body has its own generator, so the result does not depend on which
    other bodies were drawn before.

    Args:
        region: arm-pose region, ``0 .. 3`` (see :data:`REGIONS`).
        index: body shape within the region, ``0 .. BODIES_PER_REGION - 1``.
        seed: selects another population of bodies.

    Returns:
        The body, float32 tensors on CPU.

    Raises:
        ValueError: if ``region`` or ``index`` is out of range.

    Examples:
        >>> a, b = sample_body(2, 3), sample_body(2, 3)
        >>> torch.equal(a.capsule_a, b.capsule_a)
        True
        >>> round(a.arm_length, 2) > 0.6
        True
    """
    _check_body_id(region, index)
    gen = torch.Generator().manual_seed(seed * 100003 + region * 1009 + index)
    u = torch.rand(12, generator=gen, dtype=torch.float64).tolist()

    def draw(lo_hi: tuple[float, float], x: float) -> float:
        return lo_hi[0] + (lo_hi[1] - lo_hi[0]) * x

    anth = ANTHROPOMETRY
    height = draw(anth["shoulder_height"], u[0])
    half_width = draw(anth["shoulder_half_width"], u[1])
    l_upper = draw(anth["upper_arm_length"], u[2])
    l_fore = draw(anth["forearm_length"], u[3])
    l_hand = draw(anth["hand_length"], u[4])
    r_upper = draw(anth["upper_arm_radius"], u[5])
    r_fore = draw(anth["forearm_radius"], u[6])
    r_hand = draw(anth["hand_radius"], u[7])
    r_lo, r_hi = anth["torso_radius"]
    r_torso = draw((r_lo, min(r_hi, half_width - TORSO_SHOULDER_GAP)), u[8])
    pose = POSE_RANGES[region]
    flex, abd, bend = (
        math.radians(draw(pose[k], x))
        for k, x in zip(("flexion", "abduction", "elbow"), u[9:12], strict=True)
    )

    shoulder = np.array([half_width, 0.0, height])
    upper_dir = np.array(
        [math.sin(abd), math.cos(abd) * math.sin(flex), -math.cos(abd) * math.cos(flex)]
    )
    bend_dir = np.array([0.0, math.cos(flex), math.sin(flex)])  # unit, orthogonal to upper_dir
    fore_dir = math.cos(bend) * upper_dir + math.sin(bend) * bend_dir
    elbow = shoulder + l_upper * upper_dir
    wrist = elbow + l_fore * fore_dir
    fingertip = wrist + l_hand * fore_dir
    hand_end = wrist + (l_hand - r_hand) * fore_dir  # the cap reaches the fingertip

    torso_a = np.array([0.0, 0.0, height - HIP_BELOW_SHOULDER])
    torso_b = np.array([0.0, 0.0, height - TORSO_TOP_BELOW_SHOULDER])
    neck = np.array([0.0, 0.0, height])
    cap_a = np.stack([torso_a, neck, shoulder, elbow, wrist])
    cap_b = np.stack([torso_b, shoulder, elbow, wrist, hand_end])
    radii = np.array([r_torso, SHOULDER_RADIUS_SCALE * r_upper, r_upper, r_fore, r_hand])

    def t(x: np.ndarray) -> Tensor:
        return torch.from_numpy(x).to(torch.float32)

    return Body(
        region=region,
        index=index,
        capsule_a=t(cap_a),
        capsule_b=t(cap_b),
        capsule_radius=t(radii),
        fingertip=t(fingertip),
        wrist=t(wrist),
        elbow=t(elbow),
        shoulder=t(shoulder),
        joints=torch.tensor([flex, abd, bend], dtype=torch.float64),
    )


def pose_arm(
    shoulder: Tensor, lengths: Tensor, hand_radius: Tensor, joints: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """The arm's capsules and polyline in another pose, batched (:func:`sample_body`'s
    construction, in torch): how a moving arm is posed each step.

    Args:
        shoulder: ``(B, 3)`` shoulder joints.
        lengths: ``(B, 3)`` upper arm, forearm and hand lengths (:attr:`Body.arm_segments`).
        hand_radius: ``(B,)``.
        joints: ``(B, 3)`` flexion, abduction and elbow angle, radians.

    Returns:
        ``a`` and ``b`` ``(B, 3, 3)``, the axes of the upper arm, forearm and hand (the
        capsules :data:`CAPSULE_NAMES` ``[2:]``), and the polyline ``(B, 4, 3)``
        fingertip, wrist, elbow, shoulder; in the dtype of ``joints``.

    Examples:
        >>> body = sample_body(1, 4)
        >>> a, b, line = pose_arm(body.shoulder[None], body.arm_segments[None],
        ...                       body.capsule_radius[None, 4], body.joints[None])
        >>> torch.allclose(b[0].float(), body.capsule_b[2:], atol=1e-6)
        True
    """
    dt = joints.dtype
    shoulder, lengths, hand_radius = shoulder.to(dt), lengths.to(dt), hand_radius.to(dt)
    flex, abd, bend = joints.unbind(-1)
    upper_dir = torch.stack([abd.sin(), abd.cos() * flex.sin(), -abd.cos() * flex.cos()], -1)
    bend_dir = torch.stack([torch.zeros_like(flex), flex.cos(), flex.sin()], -1)
    fore_dir = bend.cos().unsqueeze(-1) * upper_dir + bend.sin().unsqueeze(-1) * bend_dir
    l_upper, l_fore, l_hand = (x.unsqueeze(-1) for x in lengths.unbind(-1))
    elbow = shoulder + l_upper * upper_dir
    wrist = elbow + l_fore * fore_dir
    fingertip = wrist + l_hand * fore_dir
    hand_end = wrist + (l_hand - hand_radius.unsqueeze(-1)) * fore_dir
    a = torch.stack([shoulder, elbow, wrist], 1)
    b = torch.stack([elbow, wrist, hand_end], 1)
    return a, b, torch.stack([fingertip, wrist, elbow, shoulder], 1)


def bodies_to_colliders(bodies: Sequence[Body], device: torch.device | str = "cpu") -> Colliders:
    """The bodies' capsules as a batch of colliders, without SAPIEN.

    Args:
        bodies: ``B`` bodies, one per env.
        device: where the tensors live.

    Returns:
        ``Colliders`` with 5 capsules per env in :data:`CAPSULE_NAMES` order, no boxes.

    Examples:
        >>> cols = bodies_to_colliders([sample_body(0, 0), sample_body(3, 1)])
        >>> tuple(cols.capsule_a.shape)
        (2, 5, 3)
    """
    if not bodies:
        raise ValueError("bodies_to_colliders needs at least one body")
    return Colliders.build(
        batch=len(bodies),
        capsules=(
            torch.stack([b.capsule_a for b in bodies]),
            torch.stack([b.capsule_b for b in bodies]),
            torch.stack([b.capsule_radius for b in bodies]),
        ),
        device=device,
    )


def make_scene() -> sapien.Scene:
    """A SAPIEN scene with CPU PhysX and no render system (works without a GPU)."""
    return sapien.Scene([sapien.physx.PhysxCpuSystem()])


def quat_x_to(direction: np.ndarray) -> np.ndarray:
    """Unit quaternion (wxyz) of the shortest rotation taking +x onto ``direction``."""
    u = direction / np.linalg.norm(direction)
    # half-way quaternion (1 + x.u, x cross u), normalised
    q = np.array([1.0 + u[0], 0.0, -u[2], u[1]])
    norm = np.linalg.norm(q)
    if norm < 1e-6:  # u = -x: any half turn about an axis orthogonal to x
        return np.array([0.0, 0.0, 0.0, 1.0])
    return q / norm


def build_body(scene: sapien.Scene, body: Body, name: str = "body") -> list[sapien.Entity]:
    """Adds a body to a scene as kinematic capsule actors.

    Each capsule is its own entity, named ``f"{name}/{capsule_name}"``, whose
    pose is the capsule's frame: origin at the axis midpoint, local x along
    ``capsule_b - capsule_a`` (SAPIEN's capsule axis), so ``capsule_a`` is at
    ``-half_length`` and ``capsule_b`` at ``+half_length`` on local x.

    Args:
        scene: the scene to add to, e.g. from :func:`make_scene`.
        body: the body, e.g. from :func:`sample_body`.
        name: prefix of the entity names.

    Returns:
        The entities, in :data:`CAPSULE_NAMES` order.

    Examples:
        >>> scene = make_scene()
        >>> [e.name for e in build_body(scene, sample_body(0, 0))][:2]
        ['body/torso', 'body/shoulder']
    """
    entities = []
    a_all = body.capsule_a.double().numpy()
    b_all = body.capsule_b.double().numpy()
    for cap, a, b, radius in zip(
        CAPSULE_NAMES, a_all, b_all, body.capsule_radius.tolist(), strict=True
    ):
        axis = b - a
        builder = scene.create_actor_builder()
        builder.add_capsule_collision(radius=radius, half_length=0.5 * float(np.linalg.norm(axis)))
        builder.set_initial_pose(sapien.Pose(0.5 * (a + b), quat_x_to(axis)))
        entities.append(builder.build_kinematic(name=f"{name}/{cap}"))
    return entities


class SceneColliders:
    """Reads the cloth colliders from SAPIEN scenes' collision shapes (one scene per env).

    The scenes are walked once, at construction: every collision shape of every
    rigid component (actors and articulation links) that is a capsule, sphere or
    box is recorded (other shape types, e.g. a ground plane, are ignored);
    entities added later are not seen. :meth:`read` then evaluates the shapes'
    world poses as they are now, so kinematic entities may move freely with
    ``set_pose`` between reads.

    Output slots: per env, the capsules, then the spheres (as capsules with
    ``a == b``), then the boxes; each type is padded to its largest count over
    the scenes, padding inactive.

    Args:
        scenes: ``B`` scenes, one per env.
        exclude: entity-name prefixes to skip (e.g. the gripper, which holds the cloth).
        device: where :meth:`read`'s tensors live.

    Attributes:
        names: per scene, the entity name of each collider slot, in the solver's
            index order (capsules incl. spheres, then boxes); ``""`` for padding.

    Examples:
        >>> scenes = [make_scene() for _ in range(2)]
        >>> for s in scenes:
        ...     _ = build_body(s, sample_body(0, 0))
        >>> reader = SceneColliders(scenes, exclude=("gripper",))
        >>> reader.names[0][2]
        'body/upper_arm'
        >>> reader.read().capsule_active.shape
        torch.Size([2, 5])
    """

    def __init__(
        self,
        scenes: Sequence[sapien.Scene],
        exclude: Sequence[str] = (),
        device: torch.device | str = "cpu",
    ) -> None:
        if not scenes:
            raise ValueError("SceneColliders needs at least one scene")
        self.device = torch.device(device)
        # a lone string is one prefix, not a sequence of one-letter prefixes
        prefixes = (exclude,) if isinstance(exclude, str) else tuple(exclude)
        entities: list[sapien.Entity] = []
        # per type: (scene index, index into `entities`, shape) in discovery order
        found: dict[str, list[tuple[int, int, object]]] = {"cap": [], "sph": [], "box": []}
        kinds = (
            (sapien.physx.PhysxCollisionShapeCapsule, "cap"),
            (sapien.physx.PhysxCollisionShapeSphere, "sph"),
            (sapien.physx.PhysxCollisionShapeBox, "box"),
        )
        for s, scene in enumerate(scenes):
            for entity in scene.entities:
                if entity.name.startswith(prefixes):
                    continue
                shapes = [
                    shape
                    for comp in entity.components
                    if isinstance(comp, sapien.physx.PhysxRigidBaseComponent)
                    for shape in comp.collision_shapes
                ]
                kept = []
                for shape in shapes:
                    for cls, kind in kinds:
                        if isinstance(shape, cls):
                            kept.append((kind, shape))
                            break
                if kept:
                    entities.append(entity)
                    for kind, shape in kept:
                        found[kind].append((s, len(entities) - 1, shape))
        self._entities = entities

        B = len(scenes)

        def counts(kind: str) -> np.ndarray:
            return np.bincount([s for s, _, _ in found[kind]], minlength=B)

        n_cap, n_sph, n_box = (int(counts(k).max(initial=0)) for k in ("cap", "sph", "box"))
        n_round = n_cap + n_sph  # capsule slots, spheres after the capsules

        def slots(kind: str, stride: int, offset: int) -> np.ndarray:
            seen = np.zeros(B, dtype=np.int64)
            out = []
            for s, _, _ in found[kind]:
                out.append(s * stride + offset + seen[s])
                seen[s] += 1
            return np.array(out, dtype=np.int64)

        self._cap_slot = slots("cap", n_round, 0)
        self._sph_slot = slots("sph", n_round, n_cap)
        self._box_slot = slots("box", n_box, 0)
        self._n_cap, self._n_sph = len(found["cap"]), len(found["sph"])
        self._n_round, self._n_box, self._batch = n_round, n_box, B

        ordered = found["cap"] + found["sph"] + found["box"]
        self._shape_entity = np.array([e for _, e, _ in ordered], dtype=np.int64)
        self._local = np.array(
            [shape.local_pose.to_transformation_matrix() for _, _, shape in ordered],
            dtype=np.float64,
        ).reshape(-1, 4, 4)
        self._half_length = np.array(
            [shape.half_length for _, _, shape in found["cap"]], dtype=np.float64
        ).reshape(-1, 1)

        # Sizes and masks do not change after construction.
        radius = np.zeros(B * n_round, dtype=np.float32)
        radius[self._cap_slot] = [shape.radius for _, _, shape in found["cap"]]
        radius[self._sph_slot] = [shape.radius for _, _, shape in found["sph"]]
        half = np.zeros((B * n_box, 3), dtype=np.float32)
        half[self._box_slot] = np.array(
            [shape.half_size for _, _, shape in found["box"]], dtype=np.float32
        ).reshape(-1, 3)
        round_active = np.zeros(B * n_round, dtype=bool)
        round_active[np.concatenate([self._cap_slot, self._sph_slot])] = True
        box_active = np.zeros(B * n_box, dtype=bool)
        box_active[self._box_slot] = True
        self._radius = torch.from_numpy(radius).reshape(B, n_round).to(self.device)
        self._box_half = torch.from_numpy(half).reshape(B, n_box, 3).to(self.device)
        self._round_active = torch.from_numpy(round_active).reshape(B, n_round).to(self.device)
        self._box_active = torch.from_numpy(box_active).reshape(B, n_box).to(self.device)

        slot_names = [""] * (B * n_round) + [""] * (B * n_box)
        all_slots = np.concatenate([self._cap_slot, self._sph_slot, B * n_round + self._box_slot])
        for slot, (_, e, _) in zip(all_slots.tolist(), ordered, strict=True):
            slot_names[slot] = entities[e].name
        self.names: list[list[str]] = [
            slot_names[s * n_round : (s + 1) * n_round]
            + slot_names[B * n_round + s * n_box : B * n_round + (s + 1) * n_box]
            for s in range(B)
        ]

    def read(self) -> Colliders:
        """The colliders at the entities' current poses.

        Returns:
            ``Colliders`` of batch ``B``; padding slots have zero size and are inactive.
        """
        B, n_round, n_box = self._batch, self._n_round, self._n_box
        if self._entities:
            poses = np.array([e.pose.to_transformation_matrix() for e in self._entities])
            world = np.matmul(poses[self._shape_entity], self._local)  # entity * local
        else:
            world = np.zeros((0, 4, 4))
        nc, ns = self._n_cap, self._n_sph
        centre = world[:, :3, 3]
        cap_axis = world[:nc, :3, 0] * self._half_length  # local x is the capsule axis

        cap_a = np.zeros((B * n_round, 3), dtype=np.float32)
        cap_b = np.zeros((B * n_round, 3), dtype=np.float32)
        cap_a[self._cap_slot] = centre[:nc] - cap_axis
        cap_b[self._cap_slot] = centre[:nc] + cap_axis
        cap_a[self._sph_slot] = centre[nc : nc + ns]
        cap_b[self._sph_slot] = centre[nc : nc + ns]
        box_center = np.zeros((B * n_box, 3), dtype=np.float32)
        box_rot = np.tile(np.eye(3, dtype=np.float32), (B * n_box, 1, 1))
        box_center[self._box_slot] = centre[nc + ns :]
        box_rot[self._box_slot] = world[nc + ns :, :3, :3]

        dev = self.device
        return Colliders(
            capsule_a=torch.from_numpy(cap_a).reshape(B, n_round, 3).to(dev),
            capsule_b=torch.from_numpy(cap_b).reshape(B, n_round, 3).to(dev),
            capsule_radius=self._radius.clone(),
            capsule_active=self._round_active.clone(),
            box_center=torch.from_numpy(box_center).reshape(B, n_box, 3).to(dev),
            box_rot=torch.from_numpy(box_rot).reshape(B, n_box, 3, 3).to(dev),
            box_half=self._box_half.clone(),
            box_active=self._box_active.clone(),
        )
