"""The cloth substeps in torch: the reference backend, on any device.

Everything inside a substep is structure-of-arrays, ``(3, B, ...)``; each phase is
a handful of batched gathers and scatters. :mod:`.cpp_backend` runs the same substeps
in C++, and the tests step both on the same states and compare.
"""

from __future__ import annotations

import math
import warnings

import torch
from tensordict import TensorDict
from torch import Tensor

from .backend import GRAVITY, Backend, StepConfig, capsule_path, step_results
from .colliders import (
    Colliders,
    box_sdf,
    box_time_of_impact,
    capsule_sdf,
    capsule_surface_motion,
    capsule_time_of_impact,
    segment_capsule_sdf,
    segment_crosses_triangle,
)
from .constants import EPS, FACE_CANDIDATES, SIDE_PASSES, TOUCH_DIST
from .model import ClothModel
from .rotations import quat_to_matrix, slerp


def _planar(t: Tensor) -> Tensor:
    """A row-major copy of ``t``, size-1 dims included: ``contiguous()`` keeps a
    transposed ``(3, 1)`` as it is, and compiled code guards on those strides too
    (a B=1 batch recompiled the substep on its second call)."""
    return torch.empty(t.shape, dtype=t.dtype, device=t.device).copy_(t)


class TorchBackend(Backend):
    """The substeps in torch, eager or compiled.

    Args:
        model: the envs it steps (any device).
        config: how a step is divided.
        compile: compile the substep with ``torch.compile``; falls back to eager
            with a warning if compilation fails.
        kernel_threads: CPU threads of the compiled kernels (inductor's
            ``cpp.threads``); ``None`` uses torch's.

    Examples:
        >>> from fcvp_rl.envs.cloth import tube_mesh
        >>> model = ClothModel.from_meshes(tube_mesh(0.06, 0.3, 12, 10), torch.arange(3),
        ...                                num_envs=2)
        >>> TorchBackend(model, StepConfig()).name
        'torch'
    """

    name = "torch"

    def __init__(
        self,
        model: ClothModel,
        config: StepConfig,
        compile: bool = False,
        kernel_threads: int | None = 1,
    ) -> None:
        super().__init__(model, config)
        dev = model.device
        self._h = config.h(dev)
        self._fracs = config.fracs(dev)
        self._gravity = torch.tensor(GRAVITY, device=dev)
        B, K = model.num_envs, model.num_pins
        pin_flat = model.pin_index + torch.arange(B, device=dev).unsqueeze(1) * model.num_particles
        valid = model.pin_mask.flatten()
        self._pin_particles = pin_flat.flatten()[valid]  # flat particle index of each real pin
        self._pin_slots = torch.nonzero(valid).flatten()  # its slot in the (B*K) pin table
        self._pin_maskf = model.pin_mask.float()  # (B, K)
        self._pin_shape = (B, K)
        tables = model.constraint_tables(self._h)
        self._colors, self._jac = tables.colors, tables.jacobi
        # a plain dict: guarding a TensorDict's internals made each compiled call 2x dearer
        self._params = dict(model.params.items())
        self._compiled = None
        if compile:
            # Every (B, P, colliders) shape is its own graph of one shared function; past
            # dynamo's default limit of 8 it would silently fall back to eager.
            limit = torch._dynamo.config.recompile_limit
            torch._dynamo.config.recompile_limit = max(limit, 64)
            options = {} if kernel_threads is None else {"cpp.threads": kernel_threads}
            # launch the substep's many small kernels from C++, not Python: 1.4-1.8x on CPU
            options["cpp_wrapper"] = dev.type == "cpu"
            self._compiled = {
                fn: torch.compile(fn, dynamic=False, options=options)
                for fn in (self._substep, self._keep_sides)
            }

    @property
    def compiles(self) -> bool:
        return self._compiled is not None

    def _gather_pins(self, x: Tensor) -> Tensor:
        """``(3, B, K)`` grasped particles of ``x`` ``(3, B, P)`` (zeros in padding)."""
        B, K = self._pin_shape
        flat = torch.zeros(3, B * K, dtype=x.dtype, device=x.device)
        flat = flat.index_copy(
            1, self._pin_slots, x.reshape(3, -1).index_select(1, self._pin_particles)
        )
        return flat.view(3, B, K)

    def _scatter_pins(self, x: Tensor, pins: Tensor) -> Tensor:
        """``x`` ``(3, B, P)`` with the grasped particles set from ``pins`` ``(3, B, K)``."""
        flat = x.reshape(3, -1).index_copy(
            1, self._pin_particles, pins.reshape(3, -1).index_select(1, self._pin_slots)
        )
        return flat.view_as(x)

    def advance(
        self, state: TensorDict, target_pos: Tensor, target_quat: Tensor, colliders: Colliders
    ) -> tuple[TensorDict, TensorDict]:
        m = self.model
        B = m.num_envs
        # Inside the substeps everything is structure-of-arrays, (3, B, ...).
        S = self.config.substeps
        start_pos = state["target_pos"]
        targets = (start_pos + self._fracs.view(S, 1, 1) * (target_pos - start_pos)).transpose(1, 2)
        rots = quat_to_matrix(slerp(state["target_quat"], target_quat, self._fracs))
        offset = state["pin_offset"]
        rels = torch.einsum("sbij,bkj->sibk", rots, offset).contiguous()  # (S, 3, B, K)
        v_target = ((target_pos - start_pos) / self.config.dt).T.contiguous()
        x = _planar(state["pos"].permute(2, 0, 1))
        v = _planar(state["vel"].permute(2, 0, 1))
        gp = _planar(state["grip_pos"].T)
        gv = _planar(state["grip_vel"].T)
        cols = (
            colliders.capsule_a.permute(2, 0, 1).contiguous(),
            colliders.capsule_b.permute(2, 0, 1).contiguous(),
            colliders.capsule_radius,
            colliders.capsule_active,
            colliders.box_center.permute(2, 0, 1).contiguous(),
            colliders.box_rot.permute(2, 3, 0, 1).contiguous(),
            colliders.box_half.permute(2, 0, 1).contiguous(),
            colliders.box_active,
        )
        path = capsule_path(colliders, self.config)
        if path is not None:  # the capsules at each substep's end, and their displacements
            path_a, path_b = (p.permute(0, 3, 1, 2).contiguous() for p in path)  # (S+1, 3, B, C)
            moves_a, moves_b = path_a[1:] - path_a[:-1], path_b[1:] - path_b[:-1]
        f_pin = torch.zeros(3, B, device=m.device)
        f_vec = torch.zeros(3, B, colliders.num_colliders, device=m.device)
        f_mag = torch.zeros(B, colliders.num_colliders, device=m.device)
        undone = torch.zeros(B, device=m.device)
        motion = None
        for s in range(S):
            if path is not None:
                cols = (path_a[s + 1], path_b[s + 1], *cols[2:])
                motion = (moves_a[s], moves_b[s])
            x, v, gp, gv, fp, fv, fm, held = self._run_substep(
                x, v, gp, gv, rels[s], targets[s], v_target, cols, motion, self._h
            )
            f_pin = f_pin + fp
            f_vec = f_vec + fv
            f_mag = f_mag + fm
            if held is not None:
                undone = undone + held
        return step_results(
            state,
            target_pos,
            target_quat,
            (x.permute(1, 2, 0), v.permute(1, 2, 0), gp.T, gv.T),
            (f_pin.T, f_vec.permute(1, 2, 0), f_mag),
            undone,
            S,
        )

    def _run_substep(self, x, v, gp, gv, rel, target, v_target, cols, motion, h):
        xp, gpp, f_robot, f_vec, f_mag, crossings = self._call(
            self._substep, x, v, gp, gv, rel, target, v_target, cols, motion, h
        )
        # the passes that undo crossings run only in a chunk where the first found one
        held = None  # (B,) crossings undone, where they ran
        if crossings is not None and bool(crossings[-1].any()):
            x_ref, *found = crossings
            xp, f_vec, f_mag, held = self._call(
                self._keep_sides, x_ref, xp, cols, f_vec, f_mag, 1.0 / (h * h), *found
            )
        v = (xp - x) / h
        gv = (gpp - gp) / h
        return xp, v, gpp, gv, f_robot, f_vec, f_mag, held

    def _call(self, fn, *args):
        """``fn(*args)``, compiled where it compiles."""
        if self._compiled is not None:
            try:
                return self._compiled[fn](*args)
            except Exception as err:  # noqa: BLE001 - any compiler failure means: run eager
                warnings.warn(
                    f"torch.compile of the cloth substep failed ({type(err).__name__}: {err}); "
                    "running eager",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._compiled = None
        return fn(*args)

    def _sdf(self, pts: Tensor, cols: tuple, c: int) -> tuple[Tensor, Tensor, Tensor]:
        """Distance ``(B, K)``, normal ``(3, B, K)`` and activity ``(B,)`` of collider
        ``c`` (capsules first) for points ``(3, B, K)``."""
        cap_a, cap_b, cap_r, cap_on, box_c, box_r, box_h, box_on = cols
        nc = cap_a.shape[-1]
        if c < nc:
            d, n = capsule_sdf(
                pts, cap_a[..., c, None], cap_b[..., c, None], cap_r[:, c, None], dim=0
            )
            return d, n, cap_on[:, c]
        c -= nc
        d, n = box_sdf(pts, box_c[..., c, None], box_r[..., c, None], box_h[..., c, None], dim=0)
        return d, n, box_on[:, c]

    def _sweep(self, start: Tensor, move: Tensor, cols: tuple, thick: Tensor, motion):
        """First contact of the grasped patch's motion with any collider.

        Args: ``start``, ``move`` ``(3, B, K)``; ``thick`` ``(B, 1)``; ``motion``: the
        capsules' end point displacements ``(3, B, C)`` x 2 this substep, or ``None``.

        Returns ``(toi (B,), normal (3, B), collider index (B,), shift)``; ``toi = inf``
        for no contact. A particle already touching a collider (within the margin) and
        moving into it is in contact at ``toi = 0``. Against a moving capsule the motion
        tested is the one relative to its surface, in the frame of its new pose: the
        particle starts where the capsule carries it (``start + shift``) and moves
        ``move - shift``; ``shift`` ``(3, B)`` is the hit particle's (zero against a
        box), ``None`` for static colliders.
        """
        cap_a, cap_b, cap_r, cap_on, box_c, box_r, box_h, box_on = cols
        B, K = start.shape[1:]
        s, d = start.unsqueeze(-1), move.unsqueeze(-1)  # (3, B, K, 1) against (3, B, 1, C)
        toi, touch, on = [], [], []
        shift = None
        if cap_a.shape[-1]:
            a, b = cap_a.unsqueeze(2), cap_b.unsqueeze(2)
            r = (cap_r + thick).unsqueeze(1)
            s_c, d_c = s, d
            if motion is not None:
                da, db = (t.unsqueeze(2) for t in motion)
                shift = capsule_surface_motion(s, a, b, da, db, dim=0)  # (3, B, K, C)
                s_c, d_c = s + shift, d - shift
            toi.append(capsule_time_of_impact(s_c, d_c, a, b, r, dim=0))
            dist, n = capsule_sdf(s_c, a, b, r, dim=0)
            touch.append((dist < TOUCH_DIST) & ((d_c * n).sum(0) < 0))
            on.append(cap_on)
        if box_c.shape[-1]:
            c, rot = box_c.unsqueeze(2), box_r.unsqueeze(3)
            half = (box_h + thick).unsqueeze(2)
            toi.append(box_time_of_impact(s, d, c, rot, half, dim=0))
            dist, n = box_sdf(s, c, rot, half, dim=0)
            touch.append((dist < TOUCH_DIST) & ((d * n).sum(0) < 0))
            on.append(box_on)
        toi = torch.where(
            torch.cat(touch, -1), torch.zeros_like(toi[0][..., :1]), torch.cat(toi, -1)
        )
        active = torch.cat(on, -1).unsqueeze(1) & self.model.pin_mask.unsqueeze(-1)
        toi = torch.where(active, toi, torch.full_like(toi, math.inf)).reshape(B, -1)
        t_min, arg = toi.min(-1)  # over (K, C)
        num_cols = cap_a.shape[-1] + box_c.shape[-1]
        k, ci = arg // num_cols, arg % num_cols
        index = k.view(1, B, 1).expand(3, B, 1)
        hit_pin = start.gather(2, index).squeeze(-1)
        hit_move = move.gather(2, index).squeeze(-1)
        if shift is not None:
            boxes = torch.zeros(3, B, K, box_c.shape[-1], device=start.device)
            flat = torch.cat([shift, boxes], -1).reshape(3, B, -1)
            shift = flat.gather(2, arg.view(1, B, 1).expand(3, B, 1)).squeeze(-1)
            hit_pin, hit_move = hit_pin + shift, hit_move - shift
        point = (hit_pin + t_min.clamp(max=1.0) * hit_move).unsqueeze(-1)
        normal = torch.zeros_like(hit_pin)
        for c in range(num_cols):  # only the argmin's normal matters; C is small
            n = self._sdf(point, cols, c)[1].squeeze(-1)
            normal = torch.where(ci == c, n, normal)
        return t_min, normal, ci, shift

    def _collide_edges(self, xp, cols, near_d, near_c, f_vec, f_mag, inv_h2):
        """Pushes mesh edges out of the capsule nearest their nearer end point.

        Particle collision alone lets a capsule slip between two particles
        that both sit on its surface (a fingertip through a stretched edge).
        This finds each edge's closest point to the axis of the active capsule
        nearest to its nearer end point (``near_d``, ``near_c`` ``(B, P)``, from
        the particle pass; testing every capsule per edge cost a quarter of the
        substep) and, where that point lies inside the capsule itself (not just
        its thickness margin: a chord between two particles resting on the margin
        dips into it), moves the edge's free end points out along the normal,
        split by their barycentric weights (averaged over the edges that push a
        particle).
        """
        m = self.model
        B, P = m.num_envs, m.num_particles
        E = m.edges.shape[1]
        i, j = m.edges[..., 0], m.edges[..., 1]  # (B, E)
        p = xp.gather(2, i.unsqueeze(0).expand(3, B, E))
        q = xp.gather(2, j.unsqueeze(0).expand(3, B, E))
        cap_a, cap_b, cap_r, cap_on = cols[:4]
        c = torch.where(
            near_d.gather(1, i) <= near_d.gather(1, j), near_c.gather(1, i), near_c.gather(1, j)
        )
        pick = c.unsqueeze(0).expand(3, B, E)
        dist, nrm, s = segment_capsule_sdf(
            p,
            q,
            cap_a.gather(2, pick),
            cap_b.gather(2, pick),
            cap_r.gather(1, c),
            dim=0,
        )
        on = cap_on.gather(1, c)
        wi, wj = m.free.float().gather(1, i), m.free.float().gather(1, j)
        # an end point in contact is the particle pass's; only the span between counts
        pen = (-dist).clamp(min=0.0) * (on & (s > 0.0) & (s < 1.0)).float()
        denom = ((1 - s) ** 2 * wi + s**2 * wj).clamp(min=EPS)
        # next to a grasped end the free end would move pen / (1 - s): cap it at 2 pen
        move_i = ((1 - s) * wi / denom).clamp(max=2.0) * pen
        move_j = (s * wj / denom).clamp(max=2.0) * pen
        hit = (pen > 0).float()
        count = torch.zeros(B, P, device=xp.device).scatter_add(1, i, hit).scatter_add(1, j, hit)
        move_i = move_i / count.gather(1, i).clamp(min=1.0)  # averaged over a particle's edges
        move_j = move_j / count.gather(1, j).clamp(min=1.0)
        dx = torch.zeros_like(xp)
        dx = dx.scatter_add(2, i.unsqueeze(0).expand(3, B, E), nrm * move_i)
        dx = dx.scatter_add(2, j.unsqueeze(0).expand(3, B, E), nrm * move_j)
        # the force of each edge's push goes to its capsule
        push = m.mass.gather(1, i) * move_i + m.mass.gather(1, j) * move_j  # (B, E)
        nc = cap_a.shape[-1]
        f_cap = torch.zeros(3, B, nc, device=xp.device).scatter_add(
            2, c.unsqueeze(0).expand(3, B, E), nrm * push
        )
        f_vec = f_vec.clone()
        f_vec[..., :nc] -= f_cap * inv_h2
        f_mag = f_mag.clone()
        f_mag[:, :nc] += torch.zeros(B, nc, device=xp.device).scatter_add(1, c, push) * inv_h2
        return xp + dx, f_vec, f_mag

    def _face_candidates(self, x: Tensor, xp: Tensor, cols: tuple) -> Tensor:
        """``(B, 3K)`` corners of the ``FACE_CANDIDATES`` faces nearest to containing a
        point of a capsule axis, for any mix of corners at ``x`` and at ``xp``.

        The keep-sides passes move some corners back from ``xp`` to ``x``, so the
        triangles they test lie in the hull of their six possible corners; every
        point of that hull is within ``R`` (the farthest corner) of the six
        corners' centroid. A face can cross an axis only where the centroid's
        distance to that axis minus ``R`` is <= 0; faces are ranked by that slack
        (over the active capsules), smallest first, once per substep.
        """
        m = self.model
        B = m.num_envs
        tri = m.faces.reshape(B, -1)  # (B, 3T)
        T = tri.shape[1] // 3
        index = tri.unsqueeze(0).expand(3, B, -1)
        v = torch.cat([x.gather(2, index), xp.gather(2, index)], 0).view(2, 3, B, T, 3)
        centre = v.mean((0, 4))  # (3, B, T)
        off = v - centre.view(1, 3, B, T, 1)
        reach = (off * off).sum(1).amax(dim=(0, 3)).sqrt()  # (B, T)
        a, b = cols[0].unsqueeze(2), cols[1].unsqueeze(2)  # (3, B, 1, C)
        ab, ac = b - a, centre.unsqueeze(-1) - a  # axis, centre from its start
        t = ((ac * ab).sum(0) / ((ab * ab).sum(0) + EPS)).clamp(0.0, 1.0)
        d = ac - t * ab
        slack = (d * d).sum(0).sqrt() - reach.unsqueeze(-1)  # (B, T, C)
        slack = torch.where(cols[3].unsqueeze(1), slack, torch.full_like(slack, math.inf))
        idx = slack.amin(-1).topk(min(FACE_CANDIDATES, T), dim=-1, largest=False).indices
        rows = torch.arange(B, device=x.device).unsqueeze(-1)
        return tri.view(B, T, 3)[rows, idx].reshape(B, -1)

    def _crossings(self, pos: Tensor, cols: tuple, flat: Tensor) -> Tensor:
        """``(B, K, C)`` bool: candidate face ``k`` (corners ``flat``) contains a point
        of active capsule ``c``'s axis."""
        B = self.model.num_envs
        a, b = cols[0].unsqueeze(2), cols[1].unsqueeze(2)  # (3, B, 1, C)
        corner = pos.gather(2, flat.unsqueeze(0).expand(3, B, -1)).view(3, B, -1, 3, 1)
        hit = segment_crosses_triangle(a, b - a, *corner.unbind(3), dim=0)
        return hit & cols[3].unsqueeze(1)

    def _keep_sides(self, x, xp, cols, f_vec, f_mag, inv_h2, flat, before, new):
        """Undoes this substep's motion of the triangles that a capsule axis newly passes
        through, so cloth stays on its side of a limb however far it stretches.

        Corners of crossing faces are undone in ``SIDE_PASSES`` passes (undoing one
        face's corners can make a neighbour cross); an env where a face still
        crosses after them keeps all its cloth where it was for this substep.
        Every pass tests the same :meth:`_face_candidates` (corners ``flat``), which
        hold every face that can cross at any mix of ``x`` and ``xp``; ``before``
        says which crossed at ``x``, ``new`` which newly cross at ``xp``. ``x`` is
        where the cloth was relative to the capsules (:meth:`_substep`'s ``x_ref``:
        carried with moving ones), what undone corners return to.

        Returns the positions, the forces, and ``(B,)`` the face-axis crossings it
        undid (over its passes; those left after them count again).
        """
        m = self.model
        B, P = m.num_envs, m.num_particles
        free = m.free
        held = torch.zeros(B, cols[0].shape[-1], device=x.device)  # undone, per capsule
        stuck = torch.zeros(B, P, dtype=torch.bool, device=x.device)
        out = xp
        for k in range(SIDE_PASSES):  # undoing some corners may make a neighbour cross
            if k > 0:
                new = self._crossings(out, cols, flat) & ~before
            hit = new.float()
            held = held + hit.sum(1)
            corners = hit.amax(-1).repeat_interleave(3, dim=1)  # (B, 3K)
            stuck = stuck | (torch.zeros(B, P, device=x.device).scatter_add(1, flat, corners) > 0)
            out = torch.where((stuck & free).unsqueeze(0), x, xp)
        # still crossing after the passes: that env's cloth does not move this substep
        left = (self._crossings(out, cols, flat) & ~before).float().sum(1)  # (B, C)
        frozen = (left.sum(-1, keepdim=True) > 0) & free
        out = torch.where(frozen.unsqueeze(0), x, out)
        held = held + left
        # the force of what was held back goes to the capsules crossed, per env
        C = held.shape[-1]
        share = held / held.sum(-1, keepdim=True).clamp(min=1.0)  # (B, C)
        f = (m.mass * (out - xp)).sum(-1)  # (3, B)
        f_vec = f_vec.clone()
        f_vec[..., :C] -= f.unsqueeze(-1) * share * inv_h2
        f_mag = f_mag.clone()
        f_mag[:, :C] += (m.mass * (out - xp).norm(dim=0)).sum(-1, keepdim=True) * share * inv_h2
        return out, f_vec, f_mag, held.sum(-1)

    def _substep(self, x, v, gp, gv, rel, target, v_target, cols, motion, h):
        """Steps 1-5 of a substep on structure-of-arrays tensors: particles ``(3, B, P)``,
        gripper ``(3, B)``, grasped offsets ``rel`` ``(3, B, K)``; ``cols`` at the
        substep's end, ``motion`` the capsules' end point displacements over it
        ``(3, B, C)`` x 2 (``None``: static). Returns the new positions before the
        keep-sides passes, the forces, and that rule's first pass (``None`` without edge
        collision): the positions it undoes motion to, the candidate faces and their
        crossings; :meth:`_run_substep` does the rest."""
        m = self.model
        prm = self._params
        B, P = m.num_envs, m.num_particles
        inv_h2 = 1.0 / (h * h)
        M = m.body_mass  # (B,)
        free = m.free.float()  # (B, P)
        mass = m.mass
        thick = prm["thickness"].unsqueeze(-1)  # (B, 1)
        mu_s = prm["friction_static"].unsqueeze(-1)
        mu_k = prm["friction_dynamic"].unsqueeze(-1)
        g = self._gravity.view(3, 1, 1)
        num_cols = cols[0].shape[-1] + cols[4].shape[-1]

        # 1. predict the free particles
        v = v * torch.exp(-prm["damping"] * h).view(1, B, 1) + g * h * free
        speed = (v * v).sum(0).sqrt()
        v = v * (prm["max_speed"].unsqueeze(-1) / (speed + EPS)).clamp(max=1.0)
        xp = x + v * h * free

        # 2. gripper body: damper towards the target velocity (implicit), gravity on the
        #    grasped cloth only, then the compliant pin to the target
        gv_damped = v_target + (gv - v_target) / (1.0 + prm["grip_damping"] * h / M)
        f_robot = M * (gv_damped - gv) / h
        gv = gv_damped + g.view(3, 1) * h * (m.patch_mass / M)
        gpp = gp + gv * h
        dl = -(gpp - target) / (1.0 / M + prm["grip_compliance"] * inv_h2)
        gpp = gpp + dl / M
        f_robot = f_robot + dl * inv_h2
        xp = self._scatter_pins(xp, gpp.unsqueeze(-1) + rel)

        # 3. distance constraints: free-free stretch edges Gauss-Seidel by colour, the rest
        #    Jacobi; grasped particles respond as the gripper body
        ci_, cj_, rest_, unilateral, wi, wj, scale = self._jac
        for _ in range(self.config.iterations):
            xf = xp.reshape(3, -1)
            for i, j, rest, w_i, w_j, full in self._colors:  # free-free edges, whole
                d = xf.index_select(1, i) - xf.index_select(1, j)
                length = (d * d).sum(0).sqrt()
                impulse = (-(length - rest) * full / (length + EPS)) * d
                xf = xf.index_add(1, i, w_i * impulse).index_add(1, j, -w_j * impulse)
            xp = xf.view(3, B, P)
            d = xf.index_select(1, ci_) - xf.index_select(1, cj_)
            length = (d * d).sum(0).sqrt()
            c = length - rest_
            c = torch.where(unilateral, c.clamp(min=0.0), c)
            impulse = (-c * scale / (length + EPS)) * d
            dx = torch.zeros_like(xf)
            dx = dx.index_add(1, ci_, wi * impulse)
            dx = dx.index_add(1, cj_, -wj * impulse)
            dx = dx.view(3, B, P)
            gpp = gpp + (self._gather_pins(dx) * self._pin_maskf).sum(-1)
            xp = self._scatter_pins(xp + dx, gpp.unsqueeze(-1) + rel)

        # 4. swept collision of the grasped patch (collide and slide)
        f_vec = torch.zeros(3, B, num_cols, device=x.device)
        f_mag = torch.zeros(B, num_cols, device=x.device)
        if num_cols > 0 and m.num_pins > 0:
            patch_old = self._gather_pins(x)
            t_min, normal, which, shift = self._sweep(
                patch_old, gpp.unsqueeze(-1) + rel - patch_old, cols, thick, motion
            )
            t_min = t_min.clamp(max=1.0)
            start, move = gp, gpp - gp
            if shift is not None:  # slide over the surface as it moves: relative motion
                start, move = gp + shift, move - shift
            rest = (1.0 - t_min) * move
            into = (rest * normal).sum(0).clamp(max=0.0)
            tangent = rest - into * normal
            t_len = (tangent * tangent).sum(0).sqrt()
            load = -into
            keep = torch.where(
                t_len < mu_s.squeeze(-1) * load,
                torch.zeros_like(t_len),
                (1.0 - mu_k.squeeze(-1) * load / (t_len + EPS)).clamp(min=0.0),
            )
            new_gpp = torch.where(t_min < 1.0, start + t_min * move + tangent * keep, gpp)
            blocked = gpp - new_gpp  # motion the collider refused, pointing into it
            onehot = torch.nn.functional.one_hot(which, num_cols).float()  # (B, C)
            f_patch = M * blocked * inv_h2  # (3, B)
            f_vec = f_vec + onehot * f_patch.unsqueeze(-1)
            f_mag = f_mag + onehot * (f_patch * f_patch).sum(0).sqrt().unsqueeze(-1)
            gpp = new_gpp
        patch = gpp.unsqueeze(-1) + rel

        # 5. discrete collision and friction, collider by collider; each particle's
        #    nearest active capsule is kept for the edge pass
        num_caps = cols[0].shape[-1]
        near_d = torch.full((B, P), math.inf, device=x.device)
        near_c = torch.zeros(B, P, dtype=torch.long, device=x.device)
        for ci in range(num_cols):
            if m.num_pins > 0:
                # the patch first: its rotation may still press it in; push the body out
                dist, nrm, on = self._sdf(patch, cols, ci)
                pen = (thick - dist).clamp(min=0.0) * (on.unsqueeze(-1) & m.pin_mask).float()
                deepest = pen.argmax(-1, keepdim=True)  # (B, 1)
                push = pen.gather(1, deepest).squeeze(-1) * nrm.gather(
                    2, deepest.unsqueeze(0).expand(3, B, 1)
                ).squeeze(-1)
                gpp = gpp + push
                patch = patch + push.unsqueeze(-1)
                f_vec[:, :, ci] -= M * push * inv_h2
                f_mag[:, ci] += (M * push * inv_h2).norm(dim=0)

            dist, nrm, on = self._sdf(xp, cols, ci)
            if ci < num_caps:
                nearer = on.unsqueeze(-1) & (dist < near_d)
                near_d = torch.where(nearer, dist, near_d)
                near_c = torch.where(nearer, ci, near_c)
            pen = (thick - dist).clamp(min=0.0) * on.unsqueeze(-1).float() * free  # (B, P)
            xp = xp + nrm * pen
            disp = xp - x
            if motion is not None and ci < num_caps:  # friction acts on the slip over the
                # moving surface, so a moving limb drags the cloth it holds
                disp = disp - capsule_surface_motion(
                    xp, *(t[..., ci, None] for t in (cols[0], cols[1], *motion)), dim=0
                )
            tangent = disp - (disp * nrm).sum(0) * nrm
            t_len = (tangent * tangent).sum(0).sqrt()
            frac = (
                torch.where(
                    t_len < mu_s * pen,
                    torch.ones_like(t_len),
                    (mu_k * pen / (t_len + EPS)).clamp(max=1.0),
                )
                * (pen > 0).float()
            )
            xp = xp - tangent * frac
            corr = nrm * pen - tangent * frac
            f_vec[:, :, ci] -= (mass * corr).sum(-1) * inv_h2
            f_mag[:, ci] += (mass * (corr * corr).sum(0).sqrt()).sum(-1) * inv_h2
        sides = self.config.edge_collision and num_caps > 0
        if sides:
            xp, f_vec, f_mag = self._collide_edges(xp, cols, near_d, near_c, f_vec, f_mag, inv_h2)
        xp = self._scatter_pins(xp, patch)
        crossings = None  # the keep-sides rule's first pass; the rest runs where it found any
        if sides:
            # the rule compares with where the cloth was relative to the capsules: each
            # particle carried by its nearest capsule's motion (unmoved where static)
            x_ref = x
            if motion is not None:
                pick = near_c.unsqueeze(0).expand(3, B, P)
                near = (t.gather(2, pick) for t in (cols[0], cols[1], *motion))
                x_ref = x + capsule_surface_motion(x, *near, dim=0)
            flat = self._face_candidates(x_ref, xp, cols)
            before = self._crossings(x_ref, cols, flat)
            crossings = (x_ref, flat, before, self._crossings(xp, cols, flat) & ~before)
        return xp, gpp, -f_robot, f_vec, f_mag, crossings
