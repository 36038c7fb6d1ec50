"""``python -m cobot_uk COMMAND [ARGS ...]``: the ``cobot-uk`` command (see ``--help``)."""

from cobot_uk.cli.commands import main

if __name__ == "__main__":
    raise SystemExit(main(prog="python -m cobot_uk"))
