"""The application layer: the ``gantrylab`` command line, its jobs and the report.

It may import every layer below it (base, model, control, sim, fast, studies,
plotting); nothing imports it.  :mod:`gantrylab.app.cli` parses and dispatches
to the table of commands in :mod:`gantrylab.app.commands`; the jobs in
:mod:`gantrylab.app.jobs` write files and figures; :mod:`gantrylab.app.report`
builds what ``gantrylab reproduce`` writes.
"""
