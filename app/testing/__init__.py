"""Testing helpers shipped with ikplay: golden-image comparison and its pytest plugin.

* :mod:`app.testing.golden` — the comparison (per-pixel tolerance, max differing fraction),
  the highlighted diff image; no pytest needed.
* :mod:`app.testing.pytest_plugin` — the ``golden`` fixture and ``--update-goldens``.

Imports nothing else of ``app`` (a student's test run loads the plugin without a GL context).
"""
