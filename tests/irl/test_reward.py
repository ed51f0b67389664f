import numpy as np
import pytest
import torch

from docirl.irl.mlirl import mlirl_reward_loss
from docirl.irl.reward import RewardConfig, RewardNet, make_reward_optimizer


def test_inputs_are_zscored_with_data_stats_and_travel_with_state_dict(hopper_data):
    net = RewardNet.from_data(hopper_data, RewardConfig(hidden=(8,)))
    np.testing.assert_allclose(net.in_mean[:11].numpy(), hopper_data.observations.mean(0), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(net.in_std[11:].numpy(), hopper_data.actions.std(0), rtol=1e-4)
    other = RewardNet(11, 3, RewardConfig(hidden=(8,)))
    other.load_state_dict(net.state_dict())
    o, a = torch.as_tensor(hopper_data.observations[:5]), torch.as_tensor(hopper_data.actions[:5])
    torch.testing.assert_close(other(o, a), net(o, a))


def test_output_is_clamped():
    net = RewardNet(2, 1, RewardConfig(hidden=(4,), clamp=10.0))
    with torch.no_grad():
        for p in net.parameters():
            p.fill_(50.0)
    r = net(torch.ones(3, 2), torch.ones(3, 1))
    assert torch.all(r == 10.0)
    assert torch.all(net(-torch.ones(3, 2) * 100, -torch.ones(3, 1) * 100) >= -10.0)


def test_wrong_shapes_and_config_raise():
    net = RewardNet(2, 1, RewardConfig(hidden=(4,)))
    with pytest.raises(ValueError, match="obs \\[B, 2\\]"):
        net(torch.ones(3, 3), torch.ones(3, 1))
    with pytest.raises(ValueError, match="activation"):
        RewardConfig(activation="gelu")


def test_mlirl_gradient_is_eq11_for_a_linear_reward():
    """With r_θ = w·x + b (no hidden layer), -∇_w L = E_E[x] - E_π[x] exactly (Eq. 11)."""
    g = torch.Generator().manual_seed(0)
    net = RewardNet(2, 1, RewardConfig(hidden=(), clamp=1e6))
    eo, ea = torch.randn(50, 2, generator=g), torch.randn(50, 1, generator=g)
    ao, aa = torch.randn(70, 2, generator=g) + 1, torch.randn(70, 1, generator=g)
    loss, _ = mlirl_reward_loss(net, eo, ea, ao, aa)
    loss.backward()
    x_e, x_a = torch.cat([eo, ea], 1), torch.cat([ao, aa], 1)
    grad_w = net.net[0].weight.grad.squeeze(0)
    torch.testing.assert_close(-grad_w, x_e.mean(0) - x_a.mean(0))
    assert abs(float(net.net[0].bias.grad)) < 1e-6  # both sides' constants cancel


def test_mlirl_reward_ranks_the_expert_action_highest():
    """1-D state, 1-D action: the expert always plays a = 0.5, the agent plays uniformly; ascending
    Eq. 11 makes r(s, ·) peak at the expert's action on the expert's states."""
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    net = RewardNet(1, 1, RewardConfig(hidden=(32, 32), lr=3e-3, weight_decay=0.0))
    opt = make_reward_optimizer(net)
    s_e = torch.rand(256, 1, generator=g)
    a_e = torch.full((256, 1), 0.5)
    for _ in range(300):
        s_a = torch.rand(256, 1, generator=g)
        a_a = torch.rand(256, 1, generator=g) * 2 - 1
        loss, _ = mlirl_reward_loss(net, s_e, a_e, s_a, a_a, l2_coef=0.01)
        opt.zero_grad()
        loss.backward()
        opt.step()
    grid = torch.linspace(-1, 1, 41)
    with torch.no_grad():
        for s in (0.2, 0.5, 0.8):
            r = net(torch.full((41, 1), s), grid[:, None])
            assert abs(float(grid[r.argmax()]) - 0.5) <= 0.15, (s, r)


def test_sigmoid_output_is_nonnegative_and_bounded():
    import torch

    from docirl.irl.reward import RewardConfig, RewardNet

    net = RewardNet(3, 2, RewardConfig(hidden=(8,), output="sigmoid", clamp=5.0))
    with torch.no_grad():
        for p in net.parameters():
            p.mul_(50)  # drive the pre-activation far into both tails
    with torch.no_grad():
        r = net(torch.randn(256, 3), torch.randn(256, 2))
    assert float(r.min()) >= 0.0 and float(r.max()) <= 5.0
    assert float(r.min()) < 0.5 and float(r.max()) > 4.5


def test_unknown_output_is_named():
    import pytest

    from docirl.irl.reward import RewardConfig

    with pytest.raises(ValueError, match="output"):
        RewardConfig(output="relu")


def test_bf16_reward_keeps_fp32_parameters_and_stays_close_to_fp32():
    """bf16 autocast changes the reward values slightly (it is really on); weights, gradients and
    outputs stay float32; a few training steps track the fp32 ones."""
    with pytest.raises(ValueError, match="RewardConfig.precision must be one of"):
        RewardConfig(precision="half")
    g = torch.Generator().manual_seed(0)
    obs, act = torch.randn(512, 4, generator=g), torch.rand(512, 2, generator=g) * 2 - 1
    nets = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(0)
        nets[precision] = RewardNet(4, 2, RewardConfig(hidden=(64, 64), precision=precision))
    r32, r16 = nets["fp32"](obs, act), nets["bf16"](obs, act)
    assert r16.dtype == torch.float32 and not torch.equal(r32, r16)
    torch.testing.assert_close(r16, r32, atol=0.05, rtol=0.02)
    for net in nets.values():
        opt = make_reward_optimizer(net)
        for _ in range(5):
            loss = net(obs, act).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    assert all(p.dtype == torch.float32 and p.grad.dtype == torch.float32 for p in nets["bf16"].parameters())
    torch.testing.assert_close(nets["bf16"](obs, act), nets["fp32"](obs, act), atol=0.05, rtol=0.02)
