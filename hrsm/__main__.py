"""``python -m hrsm`` runs the command line."""

from hrsm.cli import main

if __name__ == "__main__":
    main()
