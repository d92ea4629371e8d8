"""Draw every built-in object (scdata.objects) on one PNG contact sheet, for eyeballing.

Usage: python scripts/builtin_contact_sheet.py [OUT.png]   (default /tmp/objects.png)
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from scdata.objects import builtin_objects


def main(out: str = "/tmp/objects.png") -> None:
    objs = builtin_objects()
    cols = 5
    rows = -(-len(objs) // cols)
    fig = plt.figure(figsize=(4 * cols, 4 * rows))
    light = np.array([0.4, -0.6, 0.7]) / np.linalg.norm([0.4, -0.6, 0.7])
    for i, obj in enumerate(objs):
        mesh = obj.mesh()
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        shade = 0.35 + 0.65 * np.clip(mesh.face_normals @ light, 0.0, 1.0)
        colors = np.column_stack((shade * 0.9, shade * 0.75, shade * 0.45, np.ones_like(shade)))
        ax.add_collection3d(Poly3DCollection(mesh.triangles, facecolors=colors, linewidths=0))
        half = mesh.extents.max() / 2.0
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        ax.set_zlim(-half, half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=25, azim=-60)
        ax.set_title(f"{obj.name}\n{mesh.extents.max() * 100:.1f} cm, {len(mesh.faces)} faces")
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(out, dpi=70)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
