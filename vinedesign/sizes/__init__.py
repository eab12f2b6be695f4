"""The parts' derived sizes: pure numpy, no mesh kernel.

One module per part module of :mod:`vinedesign.parts`, holding that part's ``*Dims`` and the
function that computes them from the design (and, for parts placed against the frame, the
layout). :func:`vinedesign.device.derive` computes them once per design and the
:class:`~vinedesign.device.Device` holds them; :mod:`vinedesign.parts` builds meshes from them.
The layers run design -> model -> sizes -> device -> parts: prediction, planning, the rules and
the controller export read sizes without loading the kernel.
"""
