"""OpenCL C sources of epr, shipped as package data (found through importlib.resources)."""
