"""``python -m cobot_uk COMMAND [ARGS ...]``: the ``cobot-uk`` command (see ``--help``)."""

from cobot_uk.cli.commands import finish, main

if __name__ == "__main__":
    finish(lambda: main(prog="python -m cobot_uk"))  # a late Ctrl-C: 130, one line
