"""The jobs behind the commands: each runs a study and writes its files, figures and summary.

A job returns a :class:`~gantrylab.app.result.JobResult`; the commands of
:mod:`gantrylab.app.commands` call them with the parsed options.
"""
