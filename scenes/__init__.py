"""Scenes shipped with epr (TOML files and the meshes they name)."""
