"""``python -m cli`` runs the calwatch CLI."""

from cli.main import main

main()
