"""Walls made of triangle meshes: loading and cleaning STL/OBJ files and the mesh topology the contact code
needs (coplanar patches, flat/sharp/boundary edges, edge ownership). See :mod:`tracdem.walls.mesh`.

Nothing heavy is imported here: trimesh (file parsing) and scipy (cells) are imported inside the functions
that use them, so ``import tracdem`` stays light.
"""
