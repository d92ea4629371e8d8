"""scdata: regenerate, score and benchmark robotic 3D shape-completion data.

``import scdata`` is light: it loads no renderer, Open3D or torch. Heavy parts load where used.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

__all__ = ["__version__", "normalize", "open_split"]


def __getattr__(name: str) -> Any:
    # Lazy re-exports keep `import scdata` free of h5py/renderer imports.
    if name == "open_split":
        from scdata.splits.reader import open_split

        return open_split
    if name == "normalize":
        from scdata.completion import normalize

        return normalize
    raise AttributeError(f"module 'scdata' has no attribute {name!r}")
