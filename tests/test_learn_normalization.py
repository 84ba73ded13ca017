"""Observation and value normalisers."""

import torch

from warp_quad.learn.normalization import RunningMeanStd, ValueNormalizer


def test_running_mean_std_equals_statistics_of_all_samples_whatever_the_split():
    g = torch.Generator().manual_seed(0)
    data = torch.randn(1000, 6, generator=g) * torch.tensor([1.0, 2.0, 0.1, 5.0, 1.0, 3.0]) + torch.arange(6.0)
    rms = RunningMeanStd(6, clip=None)
    for chunk in torch.split(data, [1, 7, 300, 92, 600]):
        rms.update(chunk)
    torch.testing.assert_close(rms.mean.float(), data.mean(0))
    torch.testing.assert_close(rms.var.float(), data.var(0, unbiased=False), rtol=1e-5, atol=1e-6)
    assert rms.count.item() == 1000
    normalized = rms.normalize(data)
    torch.testing.assert_close(normalized.mean(0), torch.zeros(6), atol=1e-4, rtol=0)
    torch.testing.assert_close(normalized.std(0, unbiased=False), torch.ones(6), atol=1e-4, rtol=0)


def test_running_mean_std_treats_leading_dims_as_samples_and_clips():
    rms = RunningMeanStd(2, clip=3.0)
    batch = torch.tensor([[[0.0, 10.0], [2.0, 10.0]], [[4.0, 10.0], [6.0, 10.0]]])  # [N=2, A=2, 2]
    rms.update(batch)
    torch.testing.assert_close(rms.mean.float(), torch.tensor([3.0, 10.0]))
    out = rms.normalize(torch.tensor([[100.0, 10.0]]))
    assert out[0, 0].item() == 3.0  # clipped
    assert abs(out[0, 1].item()) < 1e-3  # constant feature -> 0, no NaN from zero variance


def test_running_mean_std_rejects_wrong_feature_shape():
    rms = RunningMeanStd(3)
    try:
        rms.update(torch.zeros(4, 2))
    except ValueError as e:
        assert "(3,)" in str(e) and "(4, 2)" in str(e)
    else:
        raise AssertionError("expected ValueError")


def test_value_normalizer_is_identity_before_update_and_inverts_after():
    vn = ValueNormalizer(beta=0.9)
    x = torch.tensor([1.0, -2.0, 3.0])
    assert torch.equal(vn.normalize(x), x) and torch.equal(vn.denormalize(x), x)
    vn.update(torch.tensor([10.0, 12.0, 14.0]))
    # one debiased update: exactly the batch mean and (population) variance
    mean, var = vn.mean_var()
    assert abs(mean.item() - 12.0) < 1e-5 and abs(var.item() - 8.0 / 3.0) < 1e-4
    torch.testing.assert_close(vn.denormalize(vn.normalize(x)), x)
    torch.testing.assert_close(vn.normalize(torch.tensor([12.0])), torch.tensor([0.0]))


def test_value_normalizer_debiased_ema():
    beta = 0.5
    vn = ValueNormalizer(beta=beta, min_var=1e-6)
    batches = [torch.tensor([2.0, 2.0]), torch.tensor([4.0, 6.0])]
    for b in batches:
        vn.update(b)
    # hand-computed: EMA of means (2, 5) -> 0.5*0.5*2 + 0.5*5 = 3.0, debias 1 - 0.25 = 0.75 -> 4.0
    # EMA of squares (4, 26) -> 1 + 13 = 14, /0.75 = 18.667; var = 18.667 - 16 = 2.667
    mean, var = vn.mean_var()
    assert abs(mean.item() - 4.0) < 1e-5
    assert abs(var.item() - (14.0 / 0.75 - 16.0)) < 1e-4


def test_normalizer_state_round_trips_through_state_dict():
    rms = RunningMeanStd(3)
    rms.update(torch.randn(50, 3) * 4 + 1)
    copy = RunningMeanStd(3)
    copy.load_state_dict(rms.state_dict())
    x = torch.randn(10, 3)
    assert torch.equal(copy.normalize(x), rms.normalize(x))
