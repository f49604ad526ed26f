"""The batched ScoutCoverage engine: N fields' state as arrays, one call steps them all.

- :mod:`~lsrc_env.batched.engine`: :class:`BatchedScoutCoverage` (reset, step, the stages
  in pipeline order, the bit rule);
- :mod:`~lsrc_env.batched.state`: :class:`FieldState`, the arrays with a leading field axis;
- :mod:`~lsrc_env.batched.kernels`: the compiled passes over the fields;
- :mod:`~lsrc_env.batched.maps`: the map update behind one call (the backends);
- :mod:`~lsrc_env.batched.torch_engine`: :class:`TorchScoutCoverage`, the same engine on
  torch tensors on any device (``device="cuda"``), its Philox normals in
  :mod:`~lsrc_env.batched.torch_random` (needs the ``rl`` extra).

The counter-based noise is :mod:`lsrc_env.random`; the batched press and fit
:mod:`lsrc_env.sensing.batched`. ``docs/batched.md`` has the design and the measurements.
"""

from lsrc_env.batched.engine import BatchedScoutCoverage
from lsrc_env.batched.state import FieldState

__all__ = ["BatchedScoutCoverage", "FieldState", "TorchScoutCoverage"]


def __getattr__(name: str):
    # TorchScoutCoverage on first use: importing the package does not import torch.
    if name == "TorchScoutCoverage":
        from lsrc_env.batched.torch_engine import TorchScoutCoverage

        return TorchScoutCoverage
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
