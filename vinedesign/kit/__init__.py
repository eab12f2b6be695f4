"""From STL files to a kit a maker can print and assemble (issue 11).

* :mod:`~vinedesign.exchange.printer` -- the design's printer, named profiles, ``--printer``, the bed-fit check;
* :mod:`~vinedesign.exchange.orient` -- each part's print frame, its bed contact and its overhangs;
* :mod:`~vinedesign.kit.plates` -- printed parts arranged on print plates (3MF);
* :mod:`~vinedesign.kit.bom` -- the bill of materials, checked against the assembly;
* :mod:`~vinedesign.kit.instructions` -- assembly steps with pictures and the wiring table;
* :mod:`~vinedesign.kit.slicer` -- PrusaSlicer, for real filament and time figures (``--slice``);
* :mod:`~vinedesign.kit.device` -- the one adapter through which the kit reads the rest of vinedesign.
"""
