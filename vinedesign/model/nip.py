"""Material stacks through the roller nip and the rubber compression they cause.

Pure math on floats or numpy arrays (no mesh kernel). Used by the design loader's cross-field
rules and by the builder's seal check.

Model (vinedesign's own; the paper gives no numbers, only the requirement that "the rollers
must allow the thicker wrinkles to pass through the roller gap, while at all times the seal at
the roller interface must prevent pressure leaks"):

* The two roller cores, of diameter ``d_core`` on axes ``C`` apart, leave a gap
  ``g = C - d_core`` between them. Each carries a rubber sleeve of thickness ``T``.
* A stack of thickness ``s`` in the nip compresses the two sleeves together by
  ``c = 2 T + s - g`` (total, both sleeves), i.e. ``c / 2`` each, assuming both sleeves are
  equally stiff. As a percentage of one sleeve: ``100 (c / 2) / T``.
* Flat tube: two walls, ``s_flat = 2 w``. It must compress the rubber (``c > 0``) or air leaks.
* Taped wrinkle, flattened in the nip: the lifted loop lies folded over, so the flat tube is
  there three times (``6 w``), and on the compensated side the pre-taped strip follows the
  inside of the loop, so the tape is there three times too: ``s_wrinkle = 6 w + 3 t_tape``
  (the worst point across the width; on the wrinkle side the tape bridges the loop once).
"""

from __future__ import annotations

import numpy as np


def flat_stack_mm(wall_thickness_mm):
    """Thickness through the nip on flat tube away from the tapes: two walls (mm)."""
    return 2.0 * np.asarray(wall_thickness_mm, dtype=float)


def wrinkle_stack_mm(wall_thickness_mm, tape_thickness_mm):
    """Thickness through the nip at a flattened, taped wrinkle: ``6 w + 3 t_tape`` (mm)."""
    return 6.0 * np.asarray(wall_thickness_mm, dtype=float) + 3.0 * np.asarray(tape_thickness_mm, dtype=float)


def rubber_compression_mm(stack_mm, core_diameter_mm, rubber_thickness_mm, centre_distance_mm):
    """Total radial compression of the two sleeves, ``2 T + s - (C - d_core)`` (mm).

    Negative means the sleeves do not touch the stack: the nip leaks.
    """
    gap = np.asarray(centre_distance_mm, dtype=float) - np.asarray(core_diameter_mm, dtype=float)
    return 2.0 * np.asarray(rubber_thickness_mm, dtype=float) + np.asarray(stack_mm, dtype=float) - gap


