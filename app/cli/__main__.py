"""``python -m app.cli``: the ``ikplay`` command (:func:`app.cli.main`)."""

import sys

from app.cli import main

sys.exit(main())
