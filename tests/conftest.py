"""Project-wide pytest configuration."""

import os

# one folder of compiled solver kernels for the whole run, the one `make setup` warmed, decided
# before any test changes HOME / XDG_CACHE_HOME: processes a test starts with a temporary HOME (the
# window tests, the installed wheel) inherit it and load the kernels instead of compiling them
if not os.environ.get("IKPLAY_CACHE_DIR") and not os.environ.get("NUMBA_CACHE_DIR"):
    from ikcore.compiled import cache_dir

    _kernels = cache_dir()
    if _kernels is not None:
        os.environ["IKPLAY_CACHE_DIR"] = str(_kernels)

# the golden-image fixture shipped with ikplay (--update-goldens), and pytester for testing it
pytest_plugins = ["app.testing.pytest_plugin", "pytester"]
