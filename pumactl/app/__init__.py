"""The app layer: the CLI and the commands that compose every layer (and the plugins)."""
