"""The browser app of ``gantrylab app``: a local server and a page of its own.

:mod:`~gantrylab.app.web.setup` checks and runs the closed loop's set-up with
the CLI's own code; :mod:`~gantrylab.app.web.designs` runs two designs of the
comparison's registry on one move; :mod:`~gantrylab.app.web.free` gives the
energy contours and a release on one of them; :mod:`~gantrylab.app.web.server`
serves the page, its assets and these runs on 127.0.0.1.
"""
