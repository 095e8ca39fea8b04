"""``python -m aiosugar``: the ``aiosugar`` command line."""

from aiosugar._cli.app import main

if __name__ == "__main__":
    main()
