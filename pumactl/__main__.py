"""``python -m pumactl``."""

from pumactl.cli import main

main()
