"""The browser app of ``gantrylab app``: a local server and a page of its own.

:mod:`~gantrylab.app.web.setup` checks and runs the closed loop's set-up with
the CLI's own code; :mod:`~gantrylab.app.web.member` runs a member of the
crane family with its LQR on the compiled engine; :mod:`~gantrylab.app.web.designs`
runs two designs of the comparison's registry on one move;
:mod:`~gantrylab.app.web.free` gives the energy contours and a release on one
of them; :mod:`~gantrylab.app.web.modes` the normal modes and a release on
one; :mod:`~gantrylab.app.web.report` writes ``gantrylab reproduce``'s report
for a page's set-up; :mod:`~gantrylab.app.web.server` serves the page, its
assets and these runs on 127.0.0.1.
"""
