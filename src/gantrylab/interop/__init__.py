"""Adapters from gantrylab's models to users' own tools."""
