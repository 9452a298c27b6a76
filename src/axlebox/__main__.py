"""``python -m axlebox``: the same command line as the ``axlebox`` script."""

from axlebox.cli import main

if __name__ == "__main__":
    main()
