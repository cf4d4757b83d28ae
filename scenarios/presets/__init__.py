"""The built-in scenario presets: one ``*.toml`` per preset, read with :mod:`importlib.resources`."""
