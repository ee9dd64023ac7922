"""Optional torch/kornia path for the human tracker's per-pixel work (``BackgroundSettings.device``).

Everything here imports torch and kornia lazily: importing ``tracking.gpu`` costs nothing, and a missing
dependency or an absent CUDA device is reported by :func:`torch_device` as one ``InputError`` line naming
the setting and the fix.

* :mod:`tracking.gpu.mog2`: OpenCV's BackgroundSubtractorMOG2 as batched torch tensors (N cameras at once),
  and :class:`tracking.gpu.mog2.TorchMOG2`, a single-camera adapter with OpenCV's interface;
* :mod:`tracking.gpu.morphology`: binary close / dilate / erode with rectangular kernels (kornia.morphology).
"""

from __future__ import annotations

from typing import Any

DEVICES = ("cpu", "torch-cpu", "cuda")
"""Values of ``BackgroundSettings.device``: "cpu" OpenCV (default), "torch-cpu" torch on the CPU, "cuda" torch on
the GPU."""


def torch_device(device: str) -> Any:
    """The ``torch.device`` for a ``BackgroundSettings.device`` value of the torch path ("torch-cpu" or "cuda").

    Raises ``tracking.errors.InputError`` (one line: the setting and the fix) when torch or kornia is not
    installed or, for "cuda", when torch sees no CUDA device."""
    from tracking.errors import InputError

    if device not in DEVICES[1:]:
        raise InputError(f"BackgroundSettings.device = {device!r} is not a torch device; expected one of "
                         f"{list(DEVICES[1:])}")
    try:
        import kornia  # noqa: F401  (checked here so that a missing kornia fails before any frame)
        import torch
    except ImportError as exc:
        raise InputError(f"BackgroundSettings.device = {device!r} needs torch and kornia ({exc.name} is not "
                         "installed): pip install '.[gpu]', or set device = \"cpu\"") from None
    if device == "cuda":
        if not torch.cuda.is_available():
            raise InputError("BackgroundSettings.device = 'cuda' but torch sees no CUDA device (this torch is "
                             f"{torch.__version__}): install a CUDA build of torch with pip install '.[gpu]' on a "
                             "machine with a GPU, or set device = \"cpu\"")
        return torch.device("cuda")
    return torch.device("cpu")
