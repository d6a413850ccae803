"""Adapters from gantrylab to users' own tools.

Each subpackage speaks one tool's language and uses only gantrylab's public
layers below it: :mod:`gantrylab.interop.control` gives python-control systems,
:mod:`gantrylab.interop.fmu` writes FMUs.
"""
