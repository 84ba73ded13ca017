"""The composite leg RMP (N x 4 legs): against the reference and the public pieces, semantics, limits, robustness."""

import dataclasses

import numpy as np
import pytest
import torch
import warp as wp

from warp_quad import rmp
from warp_quad.rmp import reference as ref

GEOM = ref.anymal_c_geometry()
G64 = ref.geometry_tensors(GEOM, torch.float64)
TP, CP = rmp.TargetRMPParams(), rmp.CollisionRMPParams()
DT = 0.02
DEFAULT_Q = torch.tensor([[0.0, 0.4, -0.8], [0.0, 0.4, -0.8], [0.0, -0.4, 0.8], [0.0, -0.4, 0.8]])
COM = torch.tensor([-0.009, 0.0, -0.063])  # whole-robot COM in the base frame, default stance (docs/ROBOT.md, "Mass")


def _state(N, seed, spread=0.35, speed=1.5):
    gen = torch.Generator().manual_seed(seed)
    q = DEFAULT_Q + spread * torch.randn(N, 4, 3, generator=gen)
    qd = speed * torch.randn(N, 4, 3, generator=gen)
    com = COM + 0.03 * torch.randn(N, 3, generator=gen)
    com_target = com + 0.05 * torch.randn(N, 3, generator=gen)
    choice = torch.randint(0, 2, (N, 4), generator=gen, dtype=torch.int32)
    return q, qd, com, com_target, choice


def _reference(q, qd, com, com_target, choice, **kw):
    kw = {
        "dt": DT,
        "target_params": TP,
        "collision_params": CP,
        "reg": rmp.DEFAULT_RESOLVE_REG,
        "curvature_fd_step": rmp.DEFAULT_CURVATURE_FD_STEP,
        **kw,
    }
    return ref.leg_rmp(q.double(), qd.double(), com.double(), com_target.double(), choice, G64, **kw)


@pytest.mark.parametrize("blend", [False, True])
@pytest.mark.parametrize("spread, rtol", [(0.1, 3e-3), (0.35, 1e-2)])
def test_leg_rmp_matches_float64_reference(blend, spread, rtol):
    """float32 Warp against the float64 reference on the same inputs. Tolerances: 3e-3 relative with all
    clearances above ~1 cm; 1e-2 where capsules touch, because the collision metric's log-slope there is
    1 / (l_m eps_m) = 5e4 per metre, so float32 position rounding (~1e-7 m) alone moves it by ~5e-3."""
    q, qd, com, com_target, choice = _state(64, seed=0, spread=spread)
    dq, qdd = rmp.leg_rmp(q, qd, com, com_target, choice, GEOM, dt=DT, blend=blend)
    dq_ref, qdd_ref = _reference(q, qd, com, com_target, choice, blend=blend)
    scale = qdd_ref.abs().max()
    assert scale > 100  # the batch exercises active collision leaves
    torch.testing.assert_close(qdd.double(), qdd_ref, rtol=rtol, atol=1e-4 * scale)
    torch.testing.assert_close(dq.double(), dq_ref, rtol=rtol, atol=1e-5)


def test_target_choice_equals_the_public_pieces_composed():
    """choice 0: FK -> target_rmp on x = com - foot -> pullback through -J_foot -> resolve."""
    q, qd, com, com_target, _ = _state(16, seed=1)
    choice = torch.zeros(16, 4, dtype=torch.int32)
    _, qdd = rmp.leg_rmp(q, qd, com, com_target, choice, GEOM, dt=DT)
    kin = rmp.leg_forward_kinematics(q, GEOM, qd=qd)
    J = -kin.foot_jacobian.reshape(-1, 3, 3)
    x = (com[:, None] - kin.foot).reshape(-1, 3)
    x0 = (com_target[:, None] - kin.foot).reshape(-1, 3)
    xd = torch.einsum("bij,bj->bi", J, qd.reshape(-1, 3))
    a, M = rmp.target_rmp(x, xd, x0)
    f, M_root = rmp.pullback(J, -kin.foot_bias_acceleration.reshape(-1, 3), a, M)
    want = rmp.resolve(f, M_root, reg=rmp.DEFAULT_RESOLVE_REG).reshape(16, 4, 3)
    torch.testing.assert_close(qdd, want, rtol=1e-4, atol=1e-3)


def test_at_target_and_at_rest_the_correction_is_zero():
    q = DEFAULT_Q.expand(3, 4, 3).contiguous()
    com = COM.expand(3, 3).contiguous()
    dq, qdd = rmp.leg_rmp(q, torch.zeros_like(q), com, com.clone(), torch.zeros(3, 4, dtype=torch.int32), GEOM, dt=DT)
    assert torch.equal(qdd, torch.zeros_like(qdd)) and torch.equal(dq, torch.zeros_like(dq))


def test_correction_is_the_scaled_clipped_position_step():
    q, qd, com, com_target, choice = _state(32, seed=2)
    clip, scale = 0.01, 0.7
    dq, qdd = rmp.leg_rmp(q, qd, com, com_target, choice, GEOM, dt=DT, correction_clip=clip, correction_scale=scale)
    want = scale * torch.clamp(qd * DT + 0.5 * DT**2 * qdd, -clip, clip)
    torch.testing.assert_close(dq, want, rtol=1e-6, atol=1e-7)
    clipped = torch.isclose(dq.abs(), torch.tensor(scale * clip), rtol=1e-6, atol=0)
    assert clipped.any() and (~clipped).any()  # both regimes exercised


def test_collision_choice_does_nothing_when_every_pair_is_beyond_the_radius():
    q, qd, com, com_target, _ = _state(8, seed=3, spread=0.05)
    tiny = dataclasses.replace(CP, metric_modulation_radius=1e-3)
    dq, qdd = rmp.leg_rmp(
        q, qd, com, com_target, torch.ones(8, 4, dtype=torch.int32), GEOM, dt=DT, collision_params=tiny
    )
    assert torch.equal(qdd, torch.zeros_like(qdd))
    torch.testing.assert_close(dq, qd * DT)


def test_blend_sums_the_leaves_by_their_metrics():
    q, qd, com, com_target, _ = _state(16, seed=4, spread=0.6)
    zeros, ones = torch.zeros(16, 4, dtype=torch.int32), torch.ones(16, 4, dtype=torch.int32)
    args = (q, qd, com, com_target)
    # blend with a silent collision leaf == target only, and with a silent target leaf == collision only
    _, blend_no_collision = rmp.leg_rmp(
        *args, ones, GEOM, dt=DT, blend=True, collision_params=dataclasses.replace(CP, metric_scalar=0.0)
    )
    _, target_only = rmp.leg_rmp(*args, zeros, GEOM, dt=DT)
    torch.testing.assert_close(blend_no_collision, target_only)
    silent_target = dataclasses.replace(TP, max_metric_scalar=0.0, min_metric_scalar=0.0)
    _, blend_no_target = rmp.leg_rmp(*args, zeros, GEOM, dt=DT, blend=True, target_params=silent_target)
    _, collision_only = rmp.leg_rmp(*args, ones, GEOM, dt=DT)
    torch.testing.assert_close(blend_no_target, collision_only)
    _, blended = rmp.leg_rmp(*args, zeros, GEOM, dt=DT, blend=True)
    active = collision_only.abs().amax(dim=-1) > 1.0  # legs with a collision leaf in range
    assert active.any()
    assert not torch.allclose(blended[active], target_only[active])
    assert not torch.allclose(blended[active], collision_only[active])


def test_collision_rmp_pushes_crossing_front_legs_apart():
    q = DEFAULT_Q.clone()[None]
    q[0, 0, 0], q[0, 1, 0] = -0.4, 0.4  # LF and RF adducted: the shanks are ~0.1 m apart
    qd = torch.zeros(1, 4, 3)
    qd[0, 0, 0], qd[0, 1, 0] = -0.5, 0.5  # and still closing
    _, qdd = rmp.leg_rmp(q, qd, COM[None], COM[None], torch.ones(1, 4, dtype=torch.int32), GEOM, dt=DT)
    assert qdd[0, 0, 0] > 1.0 and qdd[0, 1, 0] < -1.0  # +HAA moves a foot to +y on every leg
    assert qdd[0, 0, 0].item() == pytest.approx(-qdd[0, 1, 0].item(), rel=1e-4)  # mirror symmetry
    assert torch.equal(qdd[0, 2:], torch.zeros(2, 3))  # hind legs have nothing within the radius


def test_target_rmp_lowers_the_foot_to_raise_the_com():
    q = DEFAULT_Q.expand(1, 4, 3).contiguous()
    target = (COM + torch.tensor([0.0, 0.0, 0.05]))[None]
    _, qdd = rmp.leg_rmp(q, torch.zeros_like(q), COM[None], target, torch.zeros(1, 4, dtype=torch.int32), GEOM, dt=DT)
    foot_acc = torch.einsum("lij,lj->li", rmp.leg_forward_kinematics(q, GEOM).foot_jacobian[0], qdd[0])
    assert (foot_acc[:, 2] < 0).all()  # every foot pushes down (relative to the trunk)
    assert (foot_acc[:, 2].abs() > 10 * foot_acc[:, :2].abs().max(dim=1).values).all()


def test_collision_curvature_is_the_second_derivative_of_the_clearance():
    """The central difference of the clearance rate (re-solved witness points) equals d^2 dist / dtau^2, also
    where a witness point slides along a segment (float64, reference maths)."""
    gen = torch.Generator().manual_seed(5)
    q = (DEFAULT_Q + 0.2 * torch.randn(64, 4, 3, generator=gen)).double()
    qd = (2.0 * torch.randn(64, 4, 3, generator=gen)).double()

    def clearance(tau):
        kin = ref.leg_kinematics(q + tau * qd, qd, G64)
        shank = {
            "a": kin["shank_a"],
            "b": kin["shank_b"],
            "a_vel": kin["shank_a_velocity"],
            "b_vel": kin["shank_b_velocity"],
            "radius": G64["shank_radius"],
        }
        zero = torch.zeros_like(q)
        trunk = {
            "a": G64["trunk_a"][0].expand_as(q),
            "b": G64["trunk_b"][0].expand_as(q),
            "a_vel": zero,
            "b_vel": zero,
            "radius": G64["trunk_radius"][0],
        }
        dist, rate, _ = ref.capsule_clearance(shank, trunk)
        return dist, rate

    tau, h = 5e-3 / qd.abs().amax(), 1e-4
    curvature = (clearance(tau)[1] - clearance(-tau)[1]) / (2 * tau)
    second = (clearance(h)[0] - 2 * clearance(0.0)[0] + clearance(-h)[0]) / h**2
    torch.testing.assert_close(curvature, second, rtol=1e-3, atol=1e-3 * second.abs().max())


def test_no_nan_for_coincident_geometry_zero_velocity_or_huge_velocity():
    collapsed = {k: np.zeros_like(v) for k, v in GEOM.items()}  # every capsule is the same point
    parallel = dict(GEOM)
    parallel["trunk_a"] = np.zeros((2, 3), np.float32)
    parallel["trunk_b"] = np.zeros((2, 3), np.float32)  # trunk capsules are points
    q, qd, com, com_target, choice = _state(8, seed=6)
    for geometry in (collapsed, parallel, GEOM):
        for velocity in (torch.zeros_like(qd), 1e4 * qd):
            for blend in (False, True):
                dq, qdd = rmp.leg_rmp(q, velocity, com, com.clone(), choice, geometry, dt=DT, blend=blend)
                assert torch.isfinite(dq).all() and torch.isfinite(qdd).all()
    same = DEFAULT_Q.expand(2, 4, 3).contiguous()  # legs at identical angles: still well defined
    dq, qdd = rmp.leg_rmp(
        same, torch.zeros_like(same), com[:2], com_target[:2], choice[:2], collapsed, dt=DT, blend=True
    )
    assert torch.isfinite(qdd).all()


def test_leg_rmp_class_reuses_its_buffers_and_matches_the_function():
    q, qd, com, com_target, choice = _state(8, seed=7)
    layer = rmp.LegRMP(8, GEOM, dt=DT, device="cpu")
    dq = layer(q, qd, com, com_target, choice)
    ptr = dq.data_ptr()
    want_dq, want_qdd = rmp.leg_rmp(q, qd, com, com_target, choice, GEOM, dt=DT)
    torch.testing.assert_close(dq, want_dq, rtol=0, atol=0)
    torch.testing.assert_close(layer.qdd_torch, want_qdd, rtol=0, atol=0)
    dq2 = layer(q, -qd, com, com_target, 1 - choice)
    assert dq2.data_ptr() == ptr and not torch.equal(dq2, want_dq)
    # the Warp entry point the environment uses, on arrays it made once
    layer.launch(
        wp.from_torch(q, dtype=wp.vec3),
        wp.from_torch(qd, dtype=wp.vec3),
        wp.from_torch(com, dtype=wp.vec3),
        wp.from_torch(com_target, dtype=wp.vec3),
        wp.from_torch(choice, dtype=wp.int32),
    )
    torch.testing.assert_close(layer.dq_torch, want_dq, rtol=0, atol=0)
    with pytest.raises(rmp.RMPInputError, match=r"q must be a wp.array of vec3f with shape \(8, 4\)"):
        layer.launch(
            wp.zeros((4, 4), dtype=wp.vec3),
            *([wp.zeros((8, 4), dtype=wp.vec3)] * 1),
            wp.zeros(8, dtype=wp.vec3),
            wp.zeros(8, dtype=wp.vec3),
            wp.zeros((8, 4), dtype=wp.int32),
        )
    lean = rmp.LegRMP(8, GEOM, dt=DT, keep_qdd=False)
    torch.testing.assert_close(lean(q, qd, com, com_target, choice), want_dq, rtol=0, atol=0)


def test_leg_rmp_numpy_in_numpy_out():
    q, qd, com, com_target, choice = (x.numpy() for x in _state(4, seed=8))
    dq, qdd = rmp.leg_rmp(q, qd, com, com_target, choice.astype(np.int64), GEOM, dt=DT)
    assert isinstance(dq, np.ndarray) and dq.shape == (4, 4, 3) and dq.dtype == np.float32


def test_leg_rmp_rejects_bad_input():
    q, qd, com, com_target, choice = _state(4, seed=9)
    with pytest.raises(rmp.RMPInputError, match=r"choice values must be 0 \(target\) or 1 \(collision\), got \[2\]"):
        rmp.leg_rmp(q, qd, com, com_target, torch.where(choice == 1, 2, choice).int(), GEOM, dt=DT)
    with pytest.raises(rmp.RMPInputError, match="integer dtype"):
        rmp.leg_rmp(q, qd, com, com_target, choice.float(), GEOM, dt=DT)
    with pytest.raises(rmp.RMPInputError, match=r"com_trunk must have shape \(B, 3\)"):
        rmp.leg_rmp(q, qd, com[:, :2], com_target, choice, GEOM, dt=DT)
    with pytest.raises(rmp.RMPInputError, match="batch size 3"):
        rmp.leg_rmp(q, qd[:3], com, com_target, choice, GEOM, dt=DT)
    with pytest.raises(rmp.RMPInputError, match="dt must be a finite number > 0"):
        rmp.leg_rmp(q, qd, com, com_target, choice, GEOM, dt=0.0)
    with pytest.raises(rmp.RMPInputError, match="NaN"):
        rmp.leg_rmp(q * float("nan"), qd, com, com_target, choice, GEOM, dt=DT)
    with pytest.raises(rmp.RMPInputError, match="num_envs"):
        rmp.LegRMP(0, GEOM, dt=DT)


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_leg_rmp_on_cuda_stays_on_cuda_and_matches_the_cpu():
    q, qd, com, com_target, choice = _state(64, seed=10)
    dq_cpu, qdd_cpu = rmp.leg_rmp(q, qd, com, com_target, choice, GEOM, dt=DT, blend=True)
    cuda = [x.cuda() for x in (q, qd, com, com_target, choice)]
    dq, qdd = rmp.leg_rmp(*cuda, GEOM, dt=DT, blend=True)
    assert dq.device.type == "cuda" and qdd.device.type == "cuda"
    torch.testing.assert_close(qdd.cpu(), qdd_cpu, rtol=1e-3, atol=1e-3 * qdd_cpu.abs().max())
    layer = rmp.LegRMP(64, GEOM, dt=DT, device="cuda:0", blend=True)
    torch.testing.assert_close(layer(*cuda), dq, rtol=0, atol=1e-6)
    # leaves, segments and algebra on CUDA tensors
    s, t, d = rmp.closest_points(*(torch.randn(32, 3, device="cuda") for _ in range(4)))
    assert s.device.type == "cuda" and torch.isfinite(d).all()
    f, M = rmp.pullback(
        torch.randn(32, 2, 3, device="cuda"),
        torch.randn(32, 2, device="cuda"),
        torch.randn(32, 2, device="cuda"),
        torch.eye(2, device="cuda").expand(32, 2, 2).contiguous(),
    )
    assert rmp.resolve(f, M).device.type == "cuda"
