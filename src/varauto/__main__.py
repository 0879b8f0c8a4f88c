"""``python -m varauto``: the command-line interface."""

from __future__ import annotations

from varauto.interfaces.cli.app import main

main()
