"""``python -m robokin`` runs the CLI."""

from robokin.cli import main

if __name__ == "__main__":
    main()
