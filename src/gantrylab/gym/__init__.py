"""Gymnasium environments of gantrylab's cranes."""
