"""``python -m latentim``: the same command line as ``latentim``."""

from latentim.cli import main

if __name__ == "__main__":
    main()
