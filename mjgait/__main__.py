import sys

from .cli import main

if __name__ == "__main__":  # worker processes import this module again: they must not run the command
    sys.exit(main())
