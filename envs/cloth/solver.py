"""Batched XPBD cloth with an impedance-controlled gripper and measured forces.

One env step of ``dt`` seconds is ``substeps`` XPBD substeps with one
constraint iteration each ("small steps", Macklin et al. 2019). Per substep:

1. predict: velocity damping, gravity, speed cap, explicit position update;
2. gripper: a proxy body (gravity-compensated, like a robot's impedance
   controller) is pulled to the commanded pose by a compliant XPBD pin; the
   grasped patch of cloth moves with it as one rigid body;
3. stretch, shear, bending (and optional tether) distance constraints: the
   stretch edges between free particles Gauss-Seidel, colour by colour, the rest
   Jacobi with a per-constraint relaxation ``omega / max(n_i, n_j)``; both keep the
   corrections momentum-conserving, so measured forces balance exactly;
4. swept (continuous) collision of the grasped patch's motion against the
   colliders, collide-and-slide with Coulomb friction: a gripper cannot drag
   cloth through a limb, however hard it pulls;
5. discrete collision of every other particle with a thickness margin and
   Coulomb friction (static and dynamic), collider by collider; then (with
   ``edge_collision``) every mesh edge against its nearest capsule, and the
   keep-sides rule: no triangle may newly cross a capsule's axis;
6. velocities from positions.

Forces come from the corrections the solver applied, ``f = m dx / h^2``,
averaged over the substeps of the step.

The solver is a thin facade: it checks inputs and hands them to one backend
(:mod:`.backend`): the torch substeps (:mod:`.torch_backend`, the reference, any
device), the same substeps in C++ (:mod:`.cpp_backend`; the tests compare the two), or
chunks of envs in threads (:mod:`.chunked`), one of those per chunk. The model
and its tables are :mod:`.model`.
"""

from __future__ import annotations

import warnings

import torch
from tensordict import TensorDict
from torch import Tensor

from . import cpp_backend
from .backend import Backend, StepConfig
from .chunked import ChunkedBackend
from .colliders import Colliders
from .model import ClothModel
from .rotations import quat_to_matrix
from .torch_backend import TorchBackend


class ClothSolver:
    """Steps a :class:`ClothModel` forward, env-batched, on any torch device.

    The solver is functional: :meth:`step` returns a new state and never
    modifies its inputs, so an env can keep cached states (settled garments)
    and reset any subset of the batch with ``state[idx] = cached[idx]``.

    Args:
        model: the batched garments.
        dt: simulated seconds per env step.
        substeps: XPBD substeps per env step. 20 at ``dt = 0.1`` keeps particle
            corrections well below limb radii.
        iterations: Jacobi constraint iterations per substep; stretch under load
            falls roughly in proportion (1 is cheapest, 2 halves the sag).
        compile: compile the substep with ``torch.compile`` (3-5x faster on
            CPU); falls back to eager with a warning if compilation fails.
        kernel_threads: CPU threads of the compiled kernels (inductor's
            ``cpp.threads``); ``None`` uses torch's. A substep is many small
            kernels, which on a 2-core machine ran 1.8x faster (B=1) and 1.25x
            faster (B=16) on one thread than on two.
        edge_collision: collide mesh edges with capsules and keep every triangle on
            its side of each capsule's axis (see :meth:`.TorchBackend._keep_sides`): without it a
            capsule thinner than the mesh spacing slips between particles. About
            2.5x the cost of a substep without it.
        backend: ``"torch"`` (any device; ``compile`` applies) or ``"cpp"``: the same
            substeps in C++ (:mod:`~fcvp_rl.envs.cloth.cpp_backend`, CPU only, built in
            seconds on first use and cached), which tests exactly the faces that
            may cross an axis instead of
            :data:`~fcvp_rl.envs.cloth.constants.FACE_CANDIDATES` per env.
        workers: step the batch as this many chunks of envs, each in its own
            thread (at most one chunk per env). Compiled CPU kernels release the
            GIL, so on 2 cores 2 workers ran a 16-env batch 1.5-1.8x faster; each
            chunk compiles its own kernels, so the first step takes longer.

    State keys (batch ``[B]``): ``pos`` ``(P, 3)``, ``vel`` ``(P, 3)``,
    ``grip_pos`` ``(3,)`` and ``grip_vel`` ``(3,)`` of the gripper body,
    ``pin_offset`` ``(K, 3)`` grasped particles in the gripper frame,
    ``target_pos`` ``(3,)`` and ``target_quat`` ``(4,)`` (wxyz) last command.

    Force keys returned by :meth:`step` (means over the step's substeps, N):
    ``pin_force`` ``(3,)`` the force the cloth exerts on the gripper, as its
    wrist sensor reads it (impedance spring and damper, gravity-compensated);
    ``contact_force`` ``(C, 3)`` the vector force the cloth exerts on each
    collider; ``contact_force_mag`` ``(C,)`` the sum of per-particle force
    magnitudes (normal and friction) on each collider. One diagnostic, a count
    summed over the substeps: ``sides_undone`` ``()`` the face-axis crossings
    the keep-sides rule undid (0 where no face would have crossed a limb).

    Examples:
        >>> import torch
        >>> from fcvp_rl.envs.cloth import ClothModel, ClothSolver, Colliders, tube_mesh
        >>> mesh = tube_mesh(radius=0.06, length=0.3, n_around=12, n_along=10)
        >>> model = ClothModel.from_meshes(mesh, torch.arange(12), num_envs=2)
        >>> solver = ClothSolver(model)
        >>> state = solver.init_state()
        >>> arm = Colliders.build(2, capsules=(torch.zeros(2, 1, 3),
        ...     torch.tensor([[[0.4, 0.0, 0.0]]]).repeat(2, 1, 1), torch.full((2, 1), 0.03)))
        >>> state, forces = solver.step(state, state["target_pos"], state["target_quat"], arm)
        >>> forces["pin_force"].shape, forces["contact_force"].shape
        (torch.Size([2, 3]), torch.Size([2, 1, 3]))
    """

    def __init__(
        self,
        model: ClothModel,
        dt: float = 0.1,
        substeps: int = 20,
        iterations: int = 1,
        compile: bool = False,
        kernel_threads: int | None = 1,
        edge_collision: bool = True,
        workers: int = 1,
        backend: str = "torch",
    ) -> None:
        if backend not in ("torch", "cpp"):
            raise ValueError(f"backend must be 'torch' or 'cpp', got {backend!r}")
        if backend == "cpp" and model.device.type != "cpu":
            raise ValueError(f"the cpp backend runs on the CPU, the model is on {model.device}")
        config = StepConfig(dt, substeps, iterations, edge_collision)
        if workers < 1:
            raise ValueError(f"need workers >= 1, got {workers}")
        if backend == "cpp":
            try:
                cpp_backend.library()
            except (RuntimeError, OSError) as err:
                warnings.warn(
                    f"C++ cloth substeps unavailable ({err}); running torch",
                    RuntimeWarning,
                    stacklevel=2,
                )
                backend = "torch"

        def make(part: ClothModel) -> Backend:
            if backend == "cpp":
                return cpp_backend.CppBackend(part, config)
            return TorchBackend(part, config, compile, kernel_threads)

        self.model = model
        self._pin_maskf = model.pin_mask.float()  # (B, K)
        self._impl = (
            ChunkedBackend(model, workers, make)
            if min(workers, model.num_envs) > 1
            else make(model)
        )

    @property
    def backend(self) -> str:
        """``"cpp"`` where the C++ substeps run, else ``"torch"`` (also after a failed
        C++ build)."""
        return self._impl.name

    @property
    def dt(self) -> float:
        """Simulated seconds per env step."""
        return self._impl.config.dt

    @property
    def substeps(self) -> int:
        """XPBD substeps per env step."""
        return self._impl.config.substeps

    @property
    def iterations(self) -> int:
        """Constraint iterations per substep."""
        return self._impl.config.iterations

    @property
    def edge_collision(self) -> bool:
        """Whether mesh edges collide and faces keep to their side of capsules."""
        return self._impl.config.edge_collision

    # ------------------------------------------------------------------ state

    def init_state(
        self,
        pos: Tensor | None = None,
        grip_pos: Tensor | None = None,
        grip_quat: Tensor | None = None,
    ) -> TensorDict:
        """A state at rest, the gripper holding the pinned particles where they are.

        Args:
            pos: ``(B, P, 3)`` particle positions (default: the rest meshes).
            grip_pos: ``(B, 3)`` gripper position (default: the grasped patch centroid).
            grip_quat: ``(B, 4)`` gripper orientation, wxyz (default: identity).
        """
        m = self.model
        B, dev = m.num_envs, m.device
        pos = m.rest_positions.clone() if pos is None else torch.as_tensor(pos).to(dev).float()
        if pos.shape != m.rest_positions.shape:
            raise ValueError(f"pos must be {tuple(m.rest_positions.shape)}, got {tuple(pos.shape)}")
        index = m.pin_index.unsqueeze(-1).expand(B, m.num_pins, 3)
        pins = pos.gather(1, index) * self._pin_maskf.unsqueeze(-1)
        if grip_pos is None:
            mask = self._pin_maskf.unsqueeze(-1)
            grip_pos = (pins * mask).sum(1) / mask.sum(1).clamp(min=1)
        if grip_quat is None:
            grip_quat = torch.tensor([1.0, 0.0, 0.0, 0.0], device=dev).repeat(B, 1)
        grip_pos = torch.as_tensor(grip_pos, dtype=torch.float32, device=dev)
        grip_quat = self._check_pose(grip_pos, grip_quat, "grip")
        rot = quat_to_matrix(grip_quat)
        offset = torch.einsum("bji,bkj->bki", rot, pins - grip_pos.unsqueeze(1))
        return TensorDict(
            {
                "pos": pos,
                "vel": torch.zeros_like(pos),
                "grip_pos": grip_pos.clone(),
                "grip_vel": torch.zeros_like(grip_pos),
                "pin_offset": offset * self._pin_maskf.unsqueeze(-1),
                "target_pos": grip_pos.clone(),
                "target_quat": grip_quat.clone(),
            },
            batch_size=[B],
            device=dev,
        )

    def _check_pose(self, pos: Tensor, quat: Tensor, name: str) -> Tensor:
        B = self.model.num_envs
        quat = torch.as_tensor(quat, dtype=torch.float32, device=self.model.device)
        if pos.shape != (B, 3) or quat.shape != (B, 4):
            raise ValueError(
                f"{name} pose must have shapes pos (B={B}, 3) and quat (B={B}, 4), got "
                f"{tuple(pos.shape)} and {tuple(quat.shape)}"
            )
        bad = ~(torch.isfinite(pos).all(-1) & torch.isfinite(quat).all(-1))
        if bool(bad.any()):
            raise ValueError(
                f"{name} pose is NaN/inf in env(s) {torch.nonzero(bad).flatten().tolist()}"
            )
        norm = quat.norm(dim=-1, keepdim=True)
        bad = (norm < 1e-6).flatten()
        if bool(bad.any()):
            raise ValueError(
                f"{name} quaternion has zero norm in env(s) {torch.nonzero(bad).flatten().tolist()}"
            )
        return quat / norm

    # ------------------------------------------------------------------ step

    def step(
        self,
        state: TensorDict,
        target_pos: Tensor,
        target_quat: Tensor,
        colliders: Colliders,
    ) -> tuple[TensorDict, TensorDict]:
        """Advances every env by ``dt``.

        The gripper target moves linearly (position) and by slerp (orientation)
        from the previous command to this one over the substeps.

        Args:
            state: the current state (see the class docstring); not modified.
            target_pos: ``(B, 3)`` commanded gripper position at the end of the step.
            target_quat: ``(B, 4)`` commanded orientation (wxyz; normalised here).
            colliders: the scene's colliders, constant during the step.

        Returns:
            ``(new_state, forces)``, both TensorDicts with batch ``[B]``.

        Raises:
            ValueError: on NaN/inf or wrongly shaped inputs, naming the env
                indices; nothing is simulated then, so no env's state changes.
        """
        m = self.model
        B = m.num_envs
        target_pos = torch.as_tensor(target_pos, dtype=torch.float32, device=m.device)
        target_quat = self._check_pose(target_pos, target_quat, "gripper target")
        if colliders.batch_size != B:
            raise ValueError(f"colliders are batched for {colliders.batch_size} envs, not {B}")
        colliders.validate(B)
        colliders = colliders.to(m.device)
        bad = ~torch.isfinite(state["pos"].reshape(B, -1)).all(-1)
        if bool(bad.any()):
            raise ValueError(
                f"cloth state is NaN/inf in env(s) {torch.nonzero(bad).flatten().tolist()}"
            )
        return self._impl.advance(state, target_pos, target_quat, colliders)
