import numpy as np
import pytest
import torch
import torch.nn as nn

from ifo_kit.nets import batched_inference, conv_output_size, nature_cnn, to_unit_float


def test_nature_cnn_maps_frames_to_features():
    net = nature_cnn(4, 3, hidden=32)
    assert conv_output_size(64) == 4
    assert net(torch.zeros(2, 4, 64, 64)).shape == (2, 3)
    assert [type(m) for m in net] == [nn.Conv2d, nn.ReLU, nn.Conv2d, nn.ReLU, nn.Conv2d,
                                      nn.ReLU, nn.Flatten, nn.Linear, nn.ReLU, nn.Linear]


def test_nature_cnn_is_seeded_and_wraps_every_weight_layer():
    torch.manual_seed(1)
    a = nature_cnn(1, 8)
    torch.manual_seed(1)
    b = nature_cnn(1, 8)
    for pa, pb in zip(a.parameters(), b.parameters()):
        assert torch.equal(pa, pb)
    wrapped = []
    nature_cnn(1, 8, wrap=lambda m: wrapped.append(type(m)) or m)
    assert wrapped == [nn.Conv2d] * 3 + [nn.Linear] * 2


def test_batched_inference_matches_one_pass_and_builds_no_graph():
    torch.manual_seed(0)
    net = nature_cnn(4, 2, hidden=16)
    x = torch.rand(23, 4, 64, 64)
    out = batched_inference(net, x, batch_size=5)
    assert out.shape == (23, 2) and not out.requires_grad
    with torch.no_grad():
        torch.testing.assert_close(out, net(x))
    with pytest.raises(ValueError, match="at least one"):
        batched_inference(net, x[:0])


def test_to_unit_float_scales_uint8_only():
    frames = np.array([[0, 255]], np.uint8)
    torch.testing.assert_close(to_unit_float(frames), torch.tensor([[0.0, 1.0]]))
    torch.testing.assert_close(to_unit_float(torch.tensor([[0.5]])), torch.tensor([[0.5]]))
