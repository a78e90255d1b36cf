"""Geometry: particle lattices for fluid regions and wall layers."""
