"""Scenes and files written for people and other tools (reports, point clouds, meshes)."""
