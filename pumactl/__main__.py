"""``python -m pumactl``: the same as the ``pumactl`` command."""

from pumactl.app.cli import main

main()
