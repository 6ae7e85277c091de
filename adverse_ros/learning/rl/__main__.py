import sys

from .train import main

if __name__ == "__main__":          # importing the package's entry point must not train
    sys.exit(main())
