"""The live design page (``vinedesign serve``): a Starlette server and a three.js page.

* :mod:`~vinedesign.web.engine`: the one adapter to the rest of vinedesign (designs, prediction,
  parts with an input-hash cache, assembly, check, plan, outputs);
* :mod:`~vinedesign.web.controls`: a control per design key, from the schema;
* :mod:`~vinedesign.web.gate`: the door every request passes (Host, Origin, session token, JSON);
* :mod:`~vinedesign.web.app`: the HTTP API and the static page (``static/``, three.js vendored);
* :mod:`~vinedesign.web.command`: the ``serve`` subcommand.

See docs/web.md.
"""
