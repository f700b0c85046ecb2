"""``python -m cli`` runs the calwatch CLI."""

from cli.main import main

# Guarded: worker processes (forkserver/spawn) re-import the main module as __mp_main__.
if __name__ == "__main__":
    main()
