"""Assembly instructions (issue 11): every instance added in exactly one step, pictures drawn,
fasteners listed, and the wiring table from the controller's pin map."""

import io

import numpy as np
import pytest

from vinedesign.assembly import assemble
from vinedesign.controller.config import DEFAULT_PINS
from vinedesign.kit import bom, instructions


@pytest.fixture(scope="module")
def asm(reference):
    return assemble(reference)


def test_every_instance_is_added_in_exactly_one_step(asm):
    steps = instructions.steps(asm)
    added = [n for s in steps for n in s.parts]
    assert sorted(added) == sorted(i.name for i in asm.instances)
    assert len(added) == len(set(added))
    for s in steps:
        for d in s.parts.values():
            assert np.linalg.norm(d) in (0.0, pytest.approx(1.0), pytest.approx(2.0))


def test_wiring_table_is_the_pin_map(asm):
    rows = instructions.wiring_rows()
    for name, gp in DEFAULT_PINS.items():
        (row,) = [r for r in rows if r[0] == name]
        assert row[1] == f"GP{gp}" and row[2] == str(instructions.PICO_PIN[gp])
    assert instructions.PICO_PIN[2] == 4 and instructions.PICO_PIN[9] == 12  # Pico datasheet pinout


def test_pictures_show_each_steps_parts_and_the_page_lists_fasteners(reference, asm):
    from PIL import Image

    steps = instructions.steps(asm)
    pics = instructions.step_pictures(asm, steps)
    assert len(pics) == len(steps)
    images = [np.asarray(Image.open(io.BytesIO(p)).convert("RGB")).astype(int) for p in pics]
    for im, s in zip(images, steps):
        assert im.shape == (640, 900, 3)
        drawn = (im < 250).any(axis=2).mean()
        assert 0.02 < drawn < 0.9  # something drawn, not all of it
        red = (im[:, :, 0] > 150) & (im[:, :, 1] < 80) & (im[:, :, 2] < 80)
        assert red.sum() > 20 or not s.parts  # insertion arrows (the base step adds no part)
    assert all(np.abs(a - b).sum() > 0 for a, b in zip(images, images[1:]))
    bought = bom.bought_parts(reference, asm)
    names = [f"instructions_step_{k}.png" for k in range(1, len(steps) + 1)]
    md = instructions.instructions_md(asm, steps, bought, names, "fit text")
    for n in names:
        assert f"]({n})" in md
    for b in bought:
        if b.key.get("joint") in {j for s in steps for j in s.joints}:
            assert f"| {b.item} | {b.quantity} |" in md
    assert "| `motor_pwm` | GP6 | 9 |" in md
    # two tapes: the three top servos only, and the supply as before
    wired = [line.split("`")[1] for line in md.splitlines() if line.startswith("| `servo_")]
    assert wired == ["servo_inducer", "servo_compensation_left", "servo_compensation_right"]
    assert "GP3 " not in md and "GP10 " not in md and "GP11 " not in md
    supply = next(b for b in bought if b.item == "power supply")
    assert supply.key == {"current_a": 2.0, "servos": 3} and "at least 2 A" in supply.spec


def test_every_bought_fastener_is_ringed_and_labelled_in_some_step(reference, reference_path):
    """Issue 24: every screw and nut line of the BOM appears in a step's picture with a callout, and
    every hole it fills is ringed there; every part a step adds has a callout with its name."""
    from vinedesign.device import load_design

    for d in (reference, load_design(reference_path.parent / "four-tape.toml")):
        asm = assemble(d)
        bought = bom.bought_parts(d, asm)
        step_list = instructions.steps(asm)
        calls = instructions.step_callouts(asm, step_list, bought)
        fasteners = [b for b in bought if b.category == "fastener"]
        assert fasteners
        for b in fasteners:
            k = next((k for k, s in enumerate(step_list) if b.key.get("joint") in s.joints), None)
            assert k is not None, b.item
            marks = instructions.step_marks(step_list[k], bought)
            assert all(any(np.allclose(h.point, m) for m in marks) for h in b.holes)
            assert any(kind == "fastener" and text.startswith(f"{b.quantity} x ") for text, _, kind in calls[k])
        for s, c in zip(step_list, calls):
            assert {t for t, _, kind in c if kind == "part"} == {n.replace("_", " ") for n in s.parts}


def test_pictures_text_keeps_its_spaces():
    """The pictures' font is a TrueType one: a space has a width (Pillow's old bitmap font had none)."""
    from PIL import Image, ImageDraw

    from vinedesign.exchange.render import font

    d = ImageDraw.Draw(Image.new("RGB", (10, 10)))
    f = font(13)
    assert d.textlength("parts on", font=f) > d.textlength("partson", font=f) + 2
