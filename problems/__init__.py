"""The scene catalogue (declarative TOML files), installed as package data."""
