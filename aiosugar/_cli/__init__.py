"""The ``aiosugar`` command line (``python -m aiosugar``, console script ``aiosugar``).

Private: the commands and their output are the interface, documented in ``docs/guides/cli.md``.
``app`` holds the typer application and what every command shares (exit codes, ``--json``,
errors); one module per command group registers its commands on it (``inspect``, ``call``,
``param``, ``lifecycle``, ``topic``); ``recipes`` loads a recipe's launcher; ``live`` joins a
running system's ROS graph for the commands that talk to one; ``output`` prints.
``import aiosugar`` never imports this package.
"""
