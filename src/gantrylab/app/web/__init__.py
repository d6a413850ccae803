"""The browser app of ``gantrylab app``: a local server and a page of its own.

:mod:`~gantrylab.app.web.setup` checks and runs a set-up with the CLI's own
code; :mod:`~gantrylab.app.web.server` serves the page, its assets and the
runs on 127.0.0.1.
"""
