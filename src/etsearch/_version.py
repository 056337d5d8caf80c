"""Version of the etsearch package."""

__version__ = "0.1.0.dev0"
