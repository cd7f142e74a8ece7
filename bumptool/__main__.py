"""``python -m bumptool`` is the same as the ``bumptool`` command."""

from bumptool.cli.main import entry

if __name__ == "__main__":
    entry()
