"""Assembly outputs of ``vinedesign build``: a 3MF file with every part placed and named, and a
preview picture (PNG) of the device at standby and with a wrinkle induced."""

from __future__ import annotations

import io

from PIL import Image

from vinedesign.assembly.assemble import Assembly
from vinedesign.device.layout import State, state
from vinedesign.exchange.render import hex_to_rgb, render
from vinedesign.exchange.threemf import Item, write_3mf
from vinedesign.parts import KINDS, kind_of

#: colour by kind of part (each part's spec names its kind, :data:`vinedesign.parts.KINDS`; bought parts grey)
COLOURS = {kind: colour for kind, (colour, _) in KINDS.items()}


def colour_of(name: str, part: str | None) -> str:
    """The colour of an instance: its part's kind's (a bought part, ``part`` None, is a vitamin)."""
    return COLOURS[kind_of(part)]


def assembly_3mf(asm: Assembly, st: State | None = None) -> bytes:
    """The assembly in one state (standby by default) as 3MF bytes, one named object per instance.

    Bought parts are marked not printable (issue 11: the file is for viewing; the print jobs are
    the plates), so a slicer shows them but never slices them."""
    st = st or state("standby")
    items = [Item(inst.name, *inst.solid.arrays(), inst.placement(st), printable=inst.part is not None)
             for inst in asm.instances]
    return write_3mf(items, f"vinedesign end-device {asm.design.hash} ({st.name})")


def preview_png(asm: Assembly, states: tuple[str, ...] = ("standby", "induced_right"), dpi: int = 110) -> bytes:
    """A picture of the assembly: one 3D view per state, side by side, parts coloured by kind.

    Drawn with the kit's Pillow renderer (issue 11: matplotlib's 3D axes took about 0.6 s of the
    build's 2 s); the frame pieces are drawn see-through so the mechanism inside them shows.
    ``dpi`` scales the picture (110: each view 660 x 605 pixels)."""
    w, h = int(6.0 * dpi), int(5.5 * dpi)
    panels = []
    for name in states:
        st = state(name)
        layers = []
        for inst in asm.instances:
            v, f = inst.posed(st).arrays()
            see_through = (inst.part or "").startswith("frame")
            layers.append((v, f, hex_to_rgb(colour_of(inst.name, inst.part)), 60 if see_through else 255))
        png = render(layers, size=(w, h), title=f"{st.name}: {st.description}  (design {asm.design.hash})")
        panels.append(Image.open(io.BytesIO(png)))
    out = Image.new("RGB", (w * len(panels), h), (255, 255, 255))
    for k, im in enumerate(panels):
        out.paste(im, (k * w, 0))
    buf = io.BytesIO()
    out.save(buf, format="PNG", compress_level=1)
    return buf.getvalue()
