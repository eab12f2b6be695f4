"""What the tool exchanges with printers, slicers and people, at the ground floor of the package.

The 3MF writer (:mod:`~vinedesign.exchange.threemf`), the renderer of pictures
(:mod:`~vinedesign.exchange.render`), the print poses (:mod:`~vinedesign.exchange.orient`) and the
printer profiles (:mod:`~vinedesign.exchange.printer`, ``printers.toml``). They read no design and
no device, so the assembly's 3MF and preview, the build and the kit all use them from above.
"""
