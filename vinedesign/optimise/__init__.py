"""Search the design space for a lighter end-device under every rule (issue 23, ``vinedesign optimise``)."""
