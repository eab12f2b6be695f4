"""Assembly outputs of ``vinedesign build``: a 3MF file with every part placed and named, and a
preview picture (PNG) of the device at standby and with a wrinkle induced."""

from __future__ import annotations

import io

import numpy as np

from vinedesign.assembly.assemble import Assembly
from vinedesign.assembly.layout import State, state
from vinedesign.kernel import to_trimesh

#: colours by kind of part (printed parts by family, bought parts grey)
COLOURS = {
    "frame": "#c9c9c9", "roller": "#4f81bd", "rubber": "#333333", "gear": "#9bbb59",
    "support_arm": "#f79646", "bonding_arm": "#c0504d", "compensation_arm": "#8064a2",
    "crank": "#f2c314", "coupler": "#f2c314", "tape_guide": "#4bacc6", "vitamin": "#7f7f7f",
}


def colour_of(name: str, part: str | None) -> str:
    if part is None:
        return COLOURS["vitamin"]
    for key in ("support_arm", "bonding_arm", "compensation_arm", "tape_guide", "frame"):
        if key in name:
            return COLOURS[key]
    if "sleeve" in name:
        return COLOURS["rubber"]
    if "roller" in name:
        return COLOURS["roller"]
    if "gear" in name:
        return COLOURS["gear"]
    if "crank" in name or "coupler" in name:
        return COLOURS["crank"]
    return COLOURS["vitamin"]


def assembly_3mf(asm: Assembly, st: State | None = None) -> bytes:
    """The assembly in one state (standby by default) as 3MF bytes, one named object per instance.

    Bought parts are marked not printable (issue 11: the file is for viewing; the print jobs are
    the plates), so a slicer shows them but never slices them."""
    from vinedesign.kit.threemf import Item, write_3mf

    st = st or state("standby")
    items = [Item(inst.name, *inst.solid.arrays(), inst.placement(st), printable=inst.part is not None)
             for inst in asm.instances]
    return write_3mf(items, f"vinedesign end-device {asm.design.hash} ({st.name})")


def preview_png(asm: Assembly, states: tuple[str, ...] = ("standby", "induced_right"), dpi: int = 110) -> bytes:
    """A picture of the assembly: one 3D view per state, side by side, parts coloured by kind."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(6.0 * len(states), 5.5), dpi=dpi)
    light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for k, name in enumerate(states):
        st = state(name)
        ax = fig.add_subplot(1, len(states), k + 1, projection="3d")
        all_tris, all_colours = [], []
        for inst in asm.instances:
            verts, faces = inst.posed(st).arrays()
            tris = verts[faces]
            normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
            n = np.linalg.norm(normals, axis=1, keepdims=True)
            shade = 0.5 + 0.5 * np.abs((normals / np.where(n > 0, n, 1)) @ light)
            base = np.array(matplotlib.colors.to_rgb(colour_of(inst.name, inst.part)))
            # the frame is drawn see-through so the mechanism inside it shows
            alpha = 0.18 if (inst.part or "").startswith("frame") else 1.0
            rgba = np.column_stack([np.clip(base[None, :] * shade[:, None], 0, 1), np.full(len(tris), alpha)])
            all_tris.append(tris)
            all_colours.append(rgba)
        tris = np.concatenate(all_tris)
        ax.add_collection3d(Poly3DCollection(tris, facecolors=np.concatenate(all_colours), edgecolors="none",
                                             linewidths=0))
        lo, hi = tris.reshape(-1, 3).min(0), tris.reshape(-1, 3).max(0)
        centre, half = (lo + hi) / 2, (hi - lo).max() / 2
        for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
            set_lim(c - half, c + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=28, azim=-35)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm, feed)")
        ax.set_zlabel("z (mm)")
        ax.set_title(f"{st.name}: {st.description}", fontsize=9)
    fig.suptitle(f"vinedesign end-device, design {asm.design.hash}", fontsize=11)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.04, top=0.9, wspace=0.05)  # no tight_layout: it draws twice
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
