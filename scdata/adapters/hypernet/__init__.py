"""The seed's hypernetwork completion model (Rosasco et al.) as a reference adapter.

Needs torch (``pip install scdata[model]``); nothing here imports torch at import time. Modules:
:mod:`~scdata.adapters.hypernet.model` (the architecture), :mod:`~scdata.adapters.hypernet.train`
(training on scdata splits), :mod:`~scdata.adapters.hypernet.adapter` (the inference adapter,
``scdata.adapters.hypernet.adapter:HypernetAdapter``). See docs/HYPERNET.md.
"""

from __future__ import annotations

#: The name under which the adapter is registered.
ADAPTER_NAME = "hypernet"
#: The adapter factory, as ``module:attribute``.
ADAPTER_FACTORY = "scdata.adapters.hypernet.adapter:HypernetAdapter"

__all__ = ["ADAPTER_FACTORY", "ADAPTER_NAME"]
