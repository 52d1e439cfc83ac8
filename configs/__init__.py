"""The shipped configs, as the package ``pumactl.configs`` once installed.

Only YAML lives here. This file makes the folder a regular package so that an
installed pumactl, editable or not, finds its configs from any working directory
(``pumactl/spec/shipped.py``; ``pyproject.toml`` maps this folder to
``pumactl.configs``).
"""
