"""Meshes from callables: marching cubes over an SDF, vertex colouring, culling. Takes
callables (numpy points in), never a model."""
