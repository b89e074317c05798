"""Building blocks shared by the networks: convolutions, soft clamp, code bias, crops.

Spatial bookkeeping is done in *fine units* (1/8 of a coarse voxel): a layer at scale ``s``
(1 = coarse, 2, 4, 8 = fine) has voxels ``8 / s`` fine units wide, and its ``offset`` is where
its first voxel starts, relative to the first voxel of the network part's input.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

CODE_DIM = 8
"""Size of a style code (geometry and texture alike)."""

LEAK = 0.02
"""Negative slope of every LeakyReLU."""


def bf16_supported(device: torch.device) -> bool:
    """Whether bf16 autocast runs natively on ``device``: a CUDA GPU with bf16, or a CPU whose
    oneDNN has bf16 kernels (AMX, AVX512-BF16). Elsewhere it is emulated, many times slower
    than fp32 (16x for a training iteration on an AVX2-only CPU)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return bool(torch.backends.mkldnn.is_available()
                and torch.ops.mkldnn._is_mkldnn_bf16_supported())


ONEDNN_MIN_SIZE = 20480
"""PyTorch's CPU dispatch gives a float32, batch-1 convolution with kernel sides of at most 3 to
oneDNN only when N * C * D * H exceeds this; below it, its native path (unfold + matmul),
which for the generators' 8- and 16-channel layers at 26-50 voxels a side is 3-10x slower
(forward and backward, measured on an AVX2 CPU)."""


def conv3d(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None = None,
           stride: int = 1, dilation: int = 1) -> torch.Tensor:
    """``F.conv3d`` without padding, steered to oneDNN on CPU where PyTorch would take its slow
    native path: a few-channel input (at most 16) is zero-padded along H just past
    ``ONEDNN_MIN_SIZE`` (at most doubling it) and the extra output rows are cut off. The rows
    kept read none of the padding, so only float rounding differs."""
    n, c, d, h, _ = x.shape
    need = ONEDNN_MIN_SIZE // max(1, n * c * d) + 1
    if (x.device.type != "cpu" or x.dtype != torch.float32 or n != 1 or c > 16
            or n * c * d * h > ONEDNN_MIN_SIZE or need > 2 * h or min(weight.shape[3:]) > 3
            or not torch.backends.mkldnn.is_available() or not torch.backends.mkldnn.enabled):
        return F.conv3d(x, weight, bias, stride=stride, dilation=dilation)
    out_h = (h - dilation * (weight.shape[3] - 1) - 1) // stride + 1
    y = F.conv3d(F.pad(x, (0, 0, 0, need - h)), weight, bias, stride=stride, dilation=dilation)
    return y[:, :, :, :out_h]


class Conv3d(nn.Conv3d):
    """``nn.Conv3d`` through ``conv3d`` (the same parameters and state dict keys), for the
    networks' convolutions: no padding, one stride and one dilation for all three dims."""

    def _conv_forward(self, x: torch.Tensor, weight: torch.Tensor,
                      bias: torch.Tensor | None) -> torch.Tensor:
        return conv3d(x, weight, bias, stride=self.stride[0], dilation=self.dilation[0])


def soft_clamp(x: torch.Tensor, slope: float = 0.002) -> torch.Tensor:
    """Piecewise linear clamp: slope 1 on [0, 1], ``slope`` outside (keeps a gradient)."""
    hard = x.clamp(0.0, 1.0)
    return hard + slope * (x - hard)


def crop3d(x: torch.Tensor, c: int) -> torch.Tensor:
    """Drop ``c`` voxels from each side of the three spatial dims of ``(B, C, D, H, W)``."""
    if c == 0:
        return x
    return x[:, :, c:-c, c:-c, c:-c]


def code_bias(
    linear: nn.Linear, code: torch.Tensor, scale: int, offset: int, size: tuple[int, int, int],
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """The per-channel bias ``W z`` of one layer, shaped to broadcast onto its output.

    code : (B, 8) vector, or (B, 8, D, H, W) field at coarse resolution whose voxel 0 is the
        first coarse voxel of the network part's input.
    scale : the layer's resolution over the coarse one (1, 2, 4 or 8).
    offset : the layer output's first voxel in fine units (a multiple of ``8 // scale``).
    size : the layer output's spatial size in its own voxels.
    dtype : the output's (the layer's activations')
    Returns (B, C, 1, 1, 1) for a vector, (B, C, *size) for a field (nearest upsampling, laid
    out channels-last like the activations it is added to).
    """
    if code.dim() == 2:  # (B, 8)
        return linear(code)[:, :, None, None, None].to(dtype)
    # (B, 8, D, H, W) -> (B, C, D, H, W) at coarse resolution; cut the coarse voxels covering
    # this layer's output, upsample them in one copy, cut the output's own voxels.
    bias = F.conv3d(code, linear.weight[:, :, None, None, None]).to(dtype)
    start = offset // (8 // scale)  # first output voxel, in this layer's voxels
    first = [start // scale] * 3
    last = [(start + n - 1) // scale + 1 for n in size]
    part = bias[:, :, first[0]:last[0], first[1]:last[1], first[2]:last[2]]
    part = part.permute(0, 2, 3, 4, 1)  # (B, d, h, w, C)
    if scale > 1:
        b, d, h, w, c = part.shape
        part = part[:, :, None, :, None, :, None, :].expand(b, d, scale, h, scale, w, scale, c)
        part = part.reshape(b, d * scale, h * scale, w * scale, c)
    s = start - first[0] * scale
    part = part[:, s:s + size[0], s:s + size[1], s:s + size[2]]
    return part.permute(0, 4, 1, 2, 3)


class BiasedConv(nn.Module):
    """A valid 3D convolution (or k4 s2 transposed convolution) plus the style-code bias.

    ``up=False``: Conv3d k3 with a dilation, no padding: the output is ``2 * dilation`` voxels
    smaller per dim. ``up=True``: the transposed conv k4 s2 of the paper (written there with
    padding 1). With padding 1 the children of input voxel ``j`` are outputs ``2j, 2j + 1`` and
    they read inputs ``j - 1 .. j + 1`` only; the fully valid ones are the children of inputs
    ``1 .. m - 2``, i.e. the padding-1 output minus 2 voxels per side, which is exactly what
    padding 3 computes: input ``(m,)`` -> ``(2(m - 2),)``, input ``j`` -> outputs
    ``[2(j - 1), 2j)``. The output starts one input voxel later than the input.
    """

    def __init__(
        self, c_in: int, c_out: int, *, dilation: int = 1, up: bool = False, coded: bool = True
    ) -> None:
        super().__init__()
        self.up = up
        if up:
            self.conv: nn.Module = nn.ConvTranspose3d(c_in, c_out, 4, stride=2, padding=3)
        else:
            self.conv = Conv3d(c_in, c_out, 3, dilation=dilation)
        self.dilation = dilation
        self.code = nn.Linear(CODE_DIM, c_out, bias=False) if coded else None
        if self.code is not None:
            # The spread that concatenating the code to the input would start with: the sum of
            # k^3 default-initialised taps of a conv with fan-in k^3 (c_in + 8).
            nn.init.normal_(self.code.weight, std=(3 * (c_in + CODE_DIM)) ** -0.5)

    def growth(self, scale_in: int) -> int:
        """How much later (fine units) the output starts than the input."""
        if self.up:
            return 8 // scale_in  # one input voxel
        return self.dilation * (8 // scale_in)

    def _conv(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        if self.up:
            return F.conv_transpose3d(x, self.conv.weight, bias, stride=2, padding=3)
        return conv3d(x, self.conv.weight, bias, dilation=self.dilation)

    def forward(
        self, x: torch.Tensor, code: torch.Tensor | None, scale: int, offset: int
    ) -> torch.Tensor:
        """x : (B, C_in, D, H, W) -> (B, C_out, D', H', W') before the activation.

        ``scale`` and ``offset`` describe this layer's *output* (see ``code_bias``).
        """
        if self.code is None or code is None:
            return self._conv(x, self.conv.bias)
        if code.dim() == 2 and code.shape[0] == 1:
            # One vector code: fold W z into the conv's own bias, which costs nothing (a
            # separate broadcast add over a 256^3 activation costs as much as the conv). In the
            # weights' precision, outside autocast: a (1, 8) x (8, C) bf16 matmul takes ~11 ms
            # on CPU, a float32 one microseconds.
            with torch.autocast(x.device.type, enabled=False):
                bias = self.conv.bias + self.code(code.to(self.code.weight.dtype))[0]
            return self._conv(x, bias)
        y = self._conv(x, self.conv.bias)
        return y.add_(code_bias(self.code, code, scale, offset, tuple(y.shape[2:]), y.dtype))
