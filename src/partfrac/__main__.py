"""``python -m partfrac``: the ``partfrac`` command (see :mod:`partfrac.cli`)."""

from partfrac.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
